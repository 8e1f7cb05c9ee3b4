"""Microseconds per control step with collision avoidance: qpik against mink and pink.

    python benchmarks/collision.py [--steps N]

Scenario, the same for every library: the Panda's flange follows a vertical circle
(radius 0.15 m, one lap in 6.3 s) that runs through a box, with a frame task
(position cost 1, orientation cost 0.5), a posture task (cost 1e-3), joint position
and velocity limits, dt = 10 ms; qpik gets the weights cost². Rows:

(a) qpik+daqp without collision avoidance;
(b) qpik+daqp with ``CollisionAvoidance([box], self_collision=True)``, min distance
    10 mm, influence 50 mm, gain 20/s: every pair of qpik's Panda capsules and the box
    that :func:`qpik.collision.collision_pairs` watches;
(c) mink with ``CollisionAvoidanceLimit`` on the same geometry (``robot.to_mjcf()`` plus
    the box) and the same pairs, min distance 10 mm, detection distance 50 mm: once with
    its default gain 0.85 (applied to Δq = q̇Δt, so its bound on q̇ is 1/Δt looser than
    the gain says) and once with the gain that makes its bound qpik's (20/s · Δt² =
    0.002);
(d) pink with ``SelfCollisionBarrier`` on the same capsules (hpp-fcl) and the box
    as a geometry fixed to the world, d_min 10 mm.

The libraries run interleaved, one step each in turn; each row gives the median and
p99 of the per-step wall time (solve and integrate), the mean tracking error and the
closest distance any watched pair reached (qpik's closed-form distances on each
library's own joint vector).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

import qpik
from qpik import constraints as qc
from qpik.collision import Box, Obstacle, Pair, PairDistances

DT = 0.01
MIN_DISTANCE, INFLUENCE, GAIN = 0.01, 0.05, 20.0
BOX = (np.array([0.55, 0.0, 0.45]), np.array([0.1, 0.4, 0.1]))  # centre, size (m)
POSITION_COST, ORIENTATION_COST, POSTURE_COST = 1.0, 0.5, 1e-3
Stepper = Callable[[int], tuple[float, np.ndarray]]  # step -> (seconds, joint vector after it)


def _target(T0: np.ndarray, k: int) -> np.ndarray:
    T = T0.copy()
    w = 0.01 * k
    T[:3, 3] += 0.15 * np.array([np.sin(w), 0.0, np.cos(w) - 1.0]) + np.array([0.15, 0.0, 0.0])
    return T


def qpik_stepper(robot: qpik.Robot, box: Obstacle | None) -> Stepper:
    track = qpik.tasks.FrameTask(
        position_weight=POSITION_COST**2, orientation_weight=ORIENTATION_COST**2, lm_damping=0.0
    )
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=POSTURE_COST**2)
    limits: list[qc.Constraint] = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    if box is not None:
        limits.append(qc.CollisionAvoidance([box], True, MIN_DISTANCE, INFLUENCE, GAIN))
    controller = qpik.Controller(robot, [track, posture], limits)
    q, T0 = robot.q_neutral.copy(), robot.fk(robot.q_neutral)

    def step(k: int) -> tuple[float, np.ndarray]:
        nonlocal q
        track.set_target(_target(T0, k))
        start = time.perf_counter()
        q = robot.integrate(q, controller.step(q, DT), DT)
        return time.perf_counter() - start, q

    return step


def mink_stepper(robot: qpik.Robot, pairs: list[Pair], gain: float) -> Stepper | None:
    try:
        import mink
        import mujoco
    except ImportError:
        return None
    centre, size = BOX
    half, at = " ".join(map(str, size / 2)), " ".join(map(str, centre))
    box = f'<geom name="box" type="box" size="{half}" pos="{at}"/>'
    model = mujoco.MjModel.from_xml_string(robot.to_mjcf().replace("<worldbody>", f"<worldbody>{box}", 1))
    configuration = mink.Configuration(model, robot.q_neutral.copy())
    track = mink.FrameTask(robot.tip, "site", position_cost=POSITION_COST, orientation_cost=ORIENTATION_COST)
    posture = mink.PostureTask(model, cost=POSTURE_COST)
    posture.set_target(robot.q_neutral.copy())
    velocities = dict(zip(robot.joint_names, robot.v_max, strict=True))
    avoid = mink.CollisionAvoidanceLimit(
        model,
        geom_pairs=[([p.a.name], [p.b.name]) for p in pairs],
        gain=gain,
        minimum_distance_from_collisions=MIN_DISTANCE,
        collision_detection_distance=INFLUENCE,
    )
    limits = [mink.ConfigurationLimit(model, gain=1.0), mink.VelocityLimit(model, velocities), avoid]
    T0 = robot.fk(robot.q_neutral)

    def step(k: int) -> tuple[float, np.ndarray]:
        track.set_target(mink.SE3.from_matrix(_target(T0, k)))
        start = time.perf_counter()
        v = mink.solve_ik(configuration, [track, posture], DT, solver="daqp", limits=limits)
        configuration.integrate_inplace(v, DT)
        return time.perf_counter() - start, configuration.q.copy()

    return step


def pink_stepper(robot: qpik.Robot, pairs: list[Pair]) -> Stepper | str:
    try:
        import hppfcl
        import pink
        import pinocchio as pin
        from pink.barriers import SelfCollisionBarrier
    except ImportError as exc:
        return f"not run: {exc}"
    model = pin.buildModelFromXML(robot.to_urdf())
    geometry = pin.GeometryModel()
    for item in robot.geometry:
        frame = model.frames[model.getFrameId(item.frame)]
        shape = item.shape
        placement = frame.placement * pin.SE3(item.offset)
        fcl = (
            hppfcl.Capsule(shape.radius, shape.length)
            if hasattr(shape, "length")
            else hppfcl.Sphere(shape.radius)
        )
        geometry.addGeometryObject(pin.GeometryObject(item.name, frame.parentJoint, placement, fcl))
    centre, size = BOX
    geometry.addGeometryObject(pin.GeometryObject("box", 0, pin.SE3(np.eye(3), centre), hppfcl.Box(*size)))
    ids = {o.name: i for i, o in enumerate(geometry.geometryObjects)}
    for p in pairs:
        geometry.addCollisionPair(pin.CollisionPair(ids[p.a.name], ids[p.b.name]))
    configuration = pink.Configuration(
        model, model.createData(), robot.q_neutral.copy(), collision_model=geometry
    )
    track = pink.tasks.FrameTask(robot.tip, position_cost=POSITION_COST, orientation_cost=ORIENTATION_COST)
    posture = pink.tasks.PostureTask(cost=POSTURE_COST)
    posture.set_target(robot.q_neutral.copy())
    limits = [pink.limits.ConfigurationLimit(model, config_limit_gain=1.0), pink.limits.VelocityLimit(model)]
    barrier = SelfCollisionBarrier(n_collision_pairs=len(pairs), gain=1.0, d_min=MIN_DISTANCE)
    T0 = robot.fk(robot.q_neutral)

    def step(k: int) -> tuple[float, np.ndarray]:
        track.set_target(pin.SE3(_target(T0, k)))
        start = time.perf_counter()
        v = pink.solve_ik(
            configuration, [track, posture], DT, solver="daqp", limits=limits, barriers=[barrier]
        )
        configuration.integrate_inplace(v, DT)
        return time.perf_counter() - start, configuration.q.copy()

    return step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--pink-steps", type=int, default=300, help="pink is slow: fewer steps")
    parser.add_argument(
        "--block", type=int, default=1, help="steps each library runs before the next takes its turn"
    )
    args = parser.parse_args()
    robot = qpik.robots.panda()
    box = Obstacle(Box(BOX[1]), pose=qpik.spatial.translation(BOX[0]), name="box")
    avoid = qc.CollisionAvoidance([box], True, MIN_DISTANCE, INFLUENCE, GAIN)
    pairs = avoid.pairs(robot)
    monitor = PairDistances(robot, [box], self_collision=True, min_distance=MIN_DISTANCE)
    steppers: dict[str, Stepper] = {
        "(a) qpik, no collision": qpik_stepper(robot, None),
        "(b) qpik + collision": qpik_stepper(robot, box),
    }
    notes = []
    for label, gain in (("(c) mink, gain 0.85", 0.85), (f"(c) mink, gain {GAIN * DT**2:g}", GAIN * DT**2)):
        stepper = mink_stepper(robot, pairs, gain)
        if stepper is None:
            notes.append(f"{label}: not run (mink or mujoco missing)")
        else:
            steppers[label] = stepper
    pink_step = pink_stepper(robot, pairs)
    T0 = robot.fk(robot.q_neutral)
    times: dict[str, list[float]] = {name: [] for name in steppers}

    visited: dict[str, list[tuple[int, np.ndarray]]] = {name: [] for name in steppers}

    def record(name: str, step: Stepper, k: int) -> None:
        seconds, q = step(k)
        times[name].append(seconds)
        visited[name].append((k, q))  # judged after the run: no other work between steps

    if isinstance(pink_step, str):
        notes.append(f"(d) pink: {pink_step}")
    else:
        times["(d) pink barrier"], visited["(d) pink barrier"] = [], []
        notes.append(f"(d) pink ran the first {args.pink_steps} steps at most (it is slow)")
    for start in range(0, args.steps, args.block):  # each library in turn, a block of steps each
        block = range(start, min(start + args.block, args.steps))
        for name, step in steppers.items():
            for k in block:
                record(name, step, k)
        for k in block:
            if not isinstance(pink_step, str) and k < args.pink_steps:
                try:
                    record("(d) pink barrier", pink_step, k)
                except Exception as exc:  # pink raises when its QP has no solution
                    notes.append(f"(d) pink stopped at step {k}: {type(exc).__name__}: {exc}")
                    pink_step = "stopped"
    errors: dict[str, list[float]] = {}
    closest: dict[str, float] = {}
    worst_pair: dict[str, str] = {}
    for name, steps in visited.items():
        errors[name] = [float(np.linalg.norm(robot.fk(q)[:3, 3] - _target(T0, k)[:3, 3])) for k, q in steps]
        distances = np.array([monitor.values(q) for _, q in steps])
        closest[name] = float(distances.min())
        worst_pair[name] = monitor.pairs[int(np.argmin(distances.min(axis=0)))].name
    base = float(np.median(times["(b) qpik + collision"]))
    print(
        f"Panda, circle through a box: {len(pairs)} watched pairs (box and self), {args.steps} steps, "
        f"in turns of {args.block} step{'s' if args.block > 1 else ''}"
    )
    print(
        f"| {'library':<24} | {'median µs':>9} | {'p99 µs':>8} | {'÷ (b)':>7} | {'mean error mm':>13} "
        f"| closest mm | {'closest pair':<16} |"
    )
    print("|" + "|".join("-" * w for w in (26, 11, 10, 9, 15, 12, 18)) + "|")
    for name in [n for n in times if times[n]]:
        t = np.array(times[name]) * 1e6
        print(
            f"| {name:<24} | {np.median(t):>9.1f} | {np.percentile(t, 99):>8.1f} | "
            f"{np.median(t) / (base * 1e6):>6.2f}× | {np.mean(errors[name]) * 1e3:>13.2f} | "
            f"{closest[name] * 1e3:>10.2f} | {worst_pair[name]:<16} |"
        )
    for note in notes:
        print(note)


if __name__ == "__main__":
    main()
