"""A target out of reach: the arm stretches towards it and comes to rest, instead of
chattering at its velocity limits.

    python examples/unreachable_target.py [--robot panda] [--plot unreachable.png]

The Panda's hand is sent 3 m away, beyond its reach, under position and velocity
limits, for 6 s at 100 Hz, three ways: qpik as it comes (its pose tasks carry an
error-dependent damping, ``lm_damping=1``), the same QP without the damping
(``lm_damping=0``), and pink when it is installed (the ``bench`` extra), which solves
that undamped problem by default. The table gives, over the last second, the fastest
joint rate and the number of sign flips of the joint rates; the plot shows the rates.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import numpy as np

import qpik
from qpik import constraints as qc
from qpik import spatial, tasks

DT, DURATION = 0.01, 6.0
FAR = np.array([3.0, 0.0, 1.5])  # m, added to the hand's neutral position

Run = tuple[np.ndarray, np.ndarray]  # joint rates (steps, n), distance to the target (steps)


def target(robot: qpik.Robot) -> np.ndarray:
    return spatial.translation(FAR) @ robot.fk(robot.q_neutral)


def run_qpik(robot: qpik.Robot, lm_damping: float | None = None) -> Run:
    """Joint rates and distances of qpik's controller (its default damping unless given)."""
    options = {} if lm_damping is None else {"lm_damping": lm_damping}
    track = tasks.FrameTask(robot.tip, **options)
    T = target(robot)
    track.set_target(T)
    controller = qpik.Controller(robot, [track], [qc.JointPositionLimits(), qc.JointVelocityLimits()])
    return _simulate(robot, lambda q: controller.step(q, DT), T, "qpik")


def run_pink(robot: qpik.Robot) -> Run | None:
    """The same with pink's FrameTask and limits (its defaults), or None without pink."""
    try:
        import pink
        import pinocchio as pin
    except ImportError:
        return None
    model = pin.buildModelFromXML(robot.to_urdf())
    configuration = pink.Configuration(model, model.createData(), robot.q_neutral.copy())
    track = pink.tasks.FrameTask(robot.tip, position_cost=1.0, orientation_cost=1.0)
    T = target(robot)
    track.set_target(pin.SE3(T))
    limits = [pink.limits.ConfigurationLimit(model), pink.limits.VelocityLimit(model)]

    def step(q: np.ndarray) -> np.ndarray:
        configuration.update(q)
        return np.asarray(pink.solve_ik(configuration, [track], DT, solver="daqp", limits=limits))

    return _simulate(robot, step, T, "pink", pink.exceptions.NoSolutionFound)


def _simulate(
    robot: qpik.Robot,
    step: Callable[[np.ndarray], np.ndarray],
    T: np.ndarray,
    name: str,
    failure: type[Exception] = qpik.QpikError,
) -> Run:
    """The run; one that raises ``failure`` ends there (and says so)."""
    q = robot.q_neutral.copy()
    rates, distances = [], []
    for k in range(round(DURATION / DT)):
        try:
            qd = step(q)
        except failure as exc:
            print(f"{name} stopped at t = {k * DT:.2f} s: {type(exc).__name__}: {exc}")
            break
        q = robot.integrate(q, qd, DT)
        rates.append(qd)
        distances.append(float(np.linalg.norm(robot.fk(q)[:3, 3] - T[:3, 3])))
    return np.array(rates), np.array(distances)


def sign_flips(rates: np.ndarray, floor: float = 1e-6) -> int:
    """Sign changes between consecutive steps of each joint's rate, counting only rates
    above ``floor`` on both sides (rounding noise about zero is rest, not chatter)."""
    moving = np.abs(rates) > floor
    flips = (np.sign(rates[1:]) != np.sign(rates[:-1])) & moving[1:] & moving[:-1]
    return int(flips.sum())


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--robot", default="panda", choices=sorted(qpik.robots.BUILTIN))
    parser.add_argument("--plot", default="unreachable.png", help="where to save the figure ('' for none)")
    args = parser.parse_args()
    robot = qpik.robots.BUILTIN[args.robot]()
    runs = {"qpik (default)": run_qpik(robot), "qpik, lm_damping=0": run_qpik(robot, 0.0)}
    pink_run = run_pink(robot)
    if pink_run is not None:
        runs["pink (defaults)"] = pink_run
    last = round(1.0 / DT)
    print(f"{robot.name}: hand sent {np.linalg.norm(FAR):.2f} m away, {DURATION:g} s at {1 / DT:g} Hz")
    print("| controller          | closest m | final m | last 1 s: max |q̇| rad/s | sign flips |")
    print("|---------------------|-----------|---------|--------------------------|------------|")
    for name, (rates, distances) in runs.items():
        tail = rates[-last:]
        print(
            f"| {name:<19} | {distances.min():>9.4f} | {distances[-1]:>7.4f} | "
            f"{np.abs(tail).max():>24.2e} | {sign_flips(tail):>10} |"
        )
    if pink_run is None:
        print("(pink not installed: pip install -e '.[bench]' to add it)")
    if args.plot:
        _plot(runs, args.plot)
        print(f"saved to {args.plot}")


def _plot(runs: dict[str, Run], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(runs), 1, figsize=(8, 2.4 * len(runs)), sharex=True, squeeze=False)
    for ax, (name, (rates, _)) in zip(axes[:, 0], runs.items(), strict=True):
        t = DT * np.arange(1, len(rates) + 1)
        ax.plot(t, rates, lw=0.8)
        span = min(1.0, len(rates) * DT)
        ax.set_title(
            f"{name}: joint rates, {sign_flips(rates[-100:])} sign flips in its last {span:g} s", fontsize=9
        )
        ax.set_ylabel("q̇ (rad/s)")
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
