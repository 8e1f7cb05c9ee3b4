"""Microseconds per control step (``step`` + ``integrate``): qpik's backends against pink and mink.

    python benchmarks/step_time.py [--steps N]

Scenario, the same for every library: a frame task on the tip (pink/mink position
cost 1, orientation cost 0.5, the whole error removed in one step) following a
circle, a posture task (cost 1e-3), joint position limits (no overshoot: gain 1) and
joint velocity limits, dt = 10 ms. A pink/mink ``cost`` c multiplies the residual
before it is squared, a qpik ``weight`` multiplies the squared residual, so qpik gets
the weights c²: 1, 0.25 and 1e-6. Next to each time the table prints the library's
mean tip position error (mm) over the run, measured with qpik's kinematics on each
library's own joint vector: the same work done. pink and mink (``pip install 'qpik[bench]'``) load the
same arm from ``robot.to_urdf()``. The libraries run interleaved, one step each in
turn, so that machine noise hits them alike; each cell is the median (p99) of the
per-step wall times of the solve and the integration (setting the target is not
timed). Table A: every library on the UR5e, the Panda and a 20-joint planar chain,
interleaved. Table B: qpik+daqp alone in the loop (warm caches), weighted and with the
posture at priority 1 (a two-level hierarchy, which pink and mink cannot express), each
as one native call (qpik.native_step) and as the Python step (``QPIK_NATIVE_STEP=0``).
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import numpy as np

import qpik
from qpik import constraints as qc

DT = 0.01
POSITION_COST, ORIENTATION_COST, POSTURE_COST = 1.0, 0.5, 1e-3  # pink/mink costs; qpik weight = cost²
Stepper = Callable[[int], tuple[float, float]]  # step -> (seconds in step + integrate, tip error in m)


def _tip_error(robot: qpik.Robot, q: np.ndarray, T: np.ndarray) -> float:
    return float(np.linalg.norm(robot.fk(q)[:3, 3] - T[:3, 3]))


def _circle(T0: np.ndarray, k: int) -> np.ndarray:
    T = T0.copy()
    T[:3, 3] += 0.05 * np.array([np.cos(0.01 * k) - 1.0, np.sin(0.01 * k), 0.0])
    return T


def qpik_stepper(robot: qpik.Robot, solver: str, hierarchy: bool = False, native: bool = True) -> Stepper:
    track = qpik.tasks.FrameTask(
        position_weight=POSITION_COST**2, orientation_weight=ORIENTATION_COST**2, lm_damping=0.0
    )
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=POSTURE_COST**2, priority=1 if hierarchy else 0)
    os.environ["QPIK_NATIVE_STEP"] = "1" if native else "0"  # read when the controller is built
    controller = qpik.Controller(
        robot, [track, posture], [qc.JointPositionLimits(), qc.JointVelocityLimits()], solver=solver
    )
    del os.environ["QPIK_NATIVE_STEP"]
    q = robot.q_neutral.copy()
    T0 = robot.fk(robot.q_neutral)

    def step(k: int) -> tuple[float, float]:
        nonlocal q
        T = _circle(T0, k)
        track.set_target(T)
        start = time.perf_counter()
        q = robot.integrate(q, controller.step(q, DT), DT)
        return time.perf_counter() - start, _tip_error(robot, q, T)

    return step


def pink_stepper(robot: qpik.Robot) -> Stepper | None:
    try:
        import pink
        import pinocchio as pin
    except ImportError:
        return None
    model = pin.buildModelFromXML(robot.to_urdf())
    configuration = pink.Configuration(model, model.createData(), robot.q_neutral.copy())
    track = pink.tasks.FrameTask(robot.tip, position_cost=POSITION_COST, orientation_cost=ORIENTATION_COST)
    posture = pink.tasks.PostureTask(cost=POSTURE_COST)
    posture.set_target(robot.q_neutral.copy())
    limits = [pink.limits.ConfigurationLimit(model, config_limit_gain=1.0), pink.limits.VelocityLimit(model)]
    T0 = robot.fk(robot.q_neutral)

    def step(k: int) -> tuple[float, float]:
        T = _circle(T0, k)
        track.set_target(pin.SE3(T))
        start = time.perf_counter()
        v = pink.solve_ik(configuration, [track, posture], DT, solver="daqp", limits=limits)
        configuration.integrate_inplace(v, DT)
        return time.perf_counter() - start, _tip_error(robot, configuration.q, T)

    return step


def mink_stepper(robot: qpik.Robot) -> Stepper | None:
    try:
        import mink
        import mujoco
    except ImportError:
        return None
    urdf = robot.to_urdf().replace(
        "<link", '<mujoco><compiler fusestatic="false" discardvisual="true"/></mujoco>\n  <link', 1
    )
    model = mujoco.MjModel.from_xml_string(urdf)
    configuration = mink.Configuration(model, robot.q_neutral.copy())
    track = mink.FrameTask(robot.tip, "body", position_cost=POSITION_COST, orientation_cost=ORIENTATION_COST)
    posture = mink.PostureTask(model, cost=POSTURE_COST)
    posture.set_target(robot.q_neutral.copy())
    velocities = dict(zip(robot.joint_names, robot.v_max, strict=True))
    limits = [mink.ConfigurationLimit(model, gain=1.0), mink.VelocityLimit(model, velocities)]
    T0 = robot.fk(robot.q_neutral)

    def step(k: int) -> tuple[float, float]:
        T = _circle(T0, k)
        track.set_target(mink.SE3.from_matrix(T))
        start = time.perf_counter()
        v = mink.solve_ik(configuration, [track, posture], DT, solver="daqp", limits=limits)
        configuration.integrate_inplace(v, DT)
        return time.perf_counter() - start, _tip_error(robot, configuration.q, T)

    return step


def measure(steppers: dict[str, Stepper], steps: int) -> dict[str, tuple[float, float, float]]:
    """Per library: median and p99 µs per step, and the mean tip error in mm."""
    times: dict[str, list[float]] = {name: [] for name in steppers}
    errors: dict[str, list[float]] = {name: [] for name in steppers}
    for k in range(steps):
        for name, step in steppers.items():
            seconds, error = step(k)
            times[name].append(seconds)
            errors[name].append(error)
    return {
        name: (
            float(np.median(t)) * 1e6,
            float(np.percentile(t, 99)) * 1e6,
            float(np.mean(errors[name])) * 1e3,
        )
        for name, t in times.items()
    }


def scenario(robot: qpik.Robot, hierarchy: bool, solvers: list[str], others: bool) -> dict[str, Stepper]:
    steppers: dict[str, Stepper] = {f"qpik+{s}": qpik_stepper(robot, s, hierarchy) for s in solvers}
    if others:
        for name, make in (("pink+daqp", pink_stepper), ("mink+daqp", mink_stepper)):
            stepper = make(robot)
            if stepper is not None:
                steppers[name] = stepper
    return steppers


def _table(title: str, groups: list[tuple[str, str, dict[str, Stepper]]], steps: int) -> None:
    """Print one interleaved measurement per group; ratios against the group's first row."""
    print(title)
    print(
        f"| {'robot':<17} | {'problem':<9} | {'library':<23} | {'median':>7} | {'p99':>7} | vs first "
        f"| tip error (mm) |"
    )
    print("|" + "|".join("-" * w for w in (19, 11, 25, 9, 9, 10, 16)) + "|")
    for robot_name, problem, steppers in groups:
        results = measure(steppers, steps)
        base = next(iter(results.values()))[0]
        for name, (median, p99, error) in results.items():
            print(
                f"| {robot_name:<17} | {problem:<9} | {name:<23} | {median:>7.1f} | {p99:>7.1f} | "
                f"{median / base:>7.2f}× | {error:>14.4f} |"
            )
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    args = parser.parse_args()
    backends = ["daqp", "proxsuite", "osqp", "qpsolvers:quadprog"]
    arms = [
        ("ur5e", qpik.robots.ur5e()),
        ("panda", qpik.robots.panda()),
        ("planar_chain(20)", qpik.robots.planar_chain(20)),
    ]
    _table(
        "A. µs per step + integrate, all libraries interleaved (one step each in turn)",
        [
            (name, "weighted", scenario(robot, False, backends if robot.n < 20 else ["daqp"], True))
            for name, robot in arms
        ],
        args.steps,
    )
    print("B. µs per step + integrate, qpik+daqp alone in the loop: median (p99)")
    print(f"| {'robot':<17} | {'step':<6} | {'weighted':>17} | {'2 levels':>17} | 2 levels / weighted |")
    print("|" + "|".join("-" * w for w in (19, 8, 19, 19, 21)) + "|")
    for name, robot in arms:
        for native in (True, False):
            flat = measure({"w": qpik_stepper(robot, "daqp", native=native)}, args.steps)["w"]
            levels = measure({"h": qpik_stepper(robot, "daqp", True, native)}, args.steps)["h"]
            print(
                f"| {name:<17} | {'native' if native else 'python':<6} | {flat[0]:>7.1f} ({flat[1]:>6.1f}) | "
                f"{levels[0]:>7.1f} ({levels[1]:>6.1f}) | {levels[0] / flat[0]:>18.2f}× |"
            )


if __name__ == "__main__":
    main()
