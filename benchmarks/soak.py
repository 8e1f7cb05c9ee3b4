"""Soak: hostile targets on every built-in robot × backend × hierarchy × acceleration limits.

    python benchmarks/soak.py [--steps N] [--jobs J] [--robots ur5e panda ...] [--backends daqp ...]
    python benchmarks/soak.py --collision [--steps N]   (collision avoidance; see collision_soak)
    python benchmarks/soak.py --mpc [--steps N]         (the MPC; see mpc_soak)

Each combination runs N control steps (dt = 4 ms) of a tracking set-up against a
target schedule meant to break it: segments of 50-400 steps, each one of

- ``reachable``: the pose of a random in-limit configuration,
- ``at limits``: the pose of a configuration with joints exactly at their limits
  (the UR5e's ±2π wrist is a singular pose),
- ``unreachable``: the current pose moved by a normal(0, 1 m) offset per axis,
- ``far``: 20 m away,
- ``held``: the current pose, held still,
- ``jumping``: a new random reachable pose every step.

Hierarchies: ``weighted`` (frame task and posture at priority 0), ``2 levels`` (the
posture at priority 1), ``3 levels`` (position, then orientation, then posture).
Constraints: position and velocity limits, plus acceleration limits (10 rad/s² where
the robot has none) in the ``accel`` runs. Per combination the table gives the steps
run, the exceptions by type (``raw`` counts any that is not a qpik error), how many
exceptions were followed by another failing step, the worst excess over the position,
velocity and acceleration limits, and the mean µs per step. All backends of one
(robot, hierarchy, accel) share one controller, swapped with ``controller.solver``.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import qpik
from qpik import constraints as qc
from qpik.mpc.budget import TIME_MARGIN

DT = 0.004
ROBOTS = ("ur5e", "panda", "iiwa14", "puma560", "planar_2link", "planar_chain")
BACKENDS = ("daqp", "proxsuite", "osqp", "qpsolvers:quadprog", "qpsolvers:clarabel")
COLLISION_BACKENDS = ("daqp", "proxsuite")  # the collision soak's default: DAQP and one other
# the collision soak's scenes: the ball still, drifting moved by set_pose alone (its twist
# estimated), drifting with its twist given, and no obstacle (the robot's own pairs only)
SCENES = ("static", "drifting", "with twist", "self only")
HIERARCHIES = ("weighted", "2 levels", "3 levels")
MODES = ("reachable", "at limits", "unreachable", "far", "held", "jumping")


@dataclass(kw_only=True)
class Counts:
    """Steps run, their exceptions and their time, in any soak."""

    steps: int = 0
    exceptions: Counter[str] = field(default_factory=Counter)
    raw: int = 0  # exceptions that are not qpik errors
    unrecovered: int = 0  # exceptions followed by another failing step
    seconds: float = 0.0  # in the step


@dataclass
class Report(Counts):
    """What one combination did."""

    robot: str
    backend: str
    hierarchy: str
    accel: bool
    # worst excess over the limits, negative while inside (how close the soak came to them)
    position: float = -np.inf  # rad or m
    velocity: float = -np.inf  # rad/s
    acceleration: float = -np.inf  # rad/s²


def make_robot(name: str) -> qpik.Robot:
    return qpik.robots.planar_chain(7) if name == "planar_chain" else qpik.robots.BUILTIN[name]()


def _bounded(robot: qpik.Robot) -> tuple[np.ndarray, np.ndarray]:
    """The joint limits, ±π where a joint has none."""
    return (
        np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi),
        np.where(np.isfinite(robot.q_max), robot.q_max, np.pi),
    )


def random_q(robot: qpik.Robot, rng: np.random.Generator, at_limits: bool = False) -> np.ndarray:
    lo, hi = _bounded(robot)
    q = rng.uniform(lo, hi)
    if at_limits:  # each joint at its lower limit, its upper limit, or anywhere
        choice = rng.integers(0, 3, robot.n)
        q = np.where(choice == 0, lo, np.where(choice == 1, hi, q))
    return q


def acceleration_limit(robot: qpik.Robot) -> np.ndarray:
    return np.where(np.isfinite(robot.a_max), robot.a_max, 10.0)


def build(
    robot: qpik.Robot, hierarchy: str, accel: bool
) -> tuple[qpik.Controller, list[qpik.tasks.PoseTask]]:
    """The controller of one combination and its tracking tasks (all get the same target)."""
    posture_priority = {"weighted": 0, "2 levels": 1, "3 levels": 2}[hierarchy]
    if hierarchy == "3 levels":
        tracking: list[qpik.tasks.PoseTask] = [
            qpik.tasks.PositionTask(lm_damping=1e-6),
            qpik.tasks.OrientationTask(weight=0.3, lm_damping=1e-6, priority=1),
        ]
    else:
        tracking = [qpik.tasks.FrameTask(position_weight=1.0, orientation_weight=0.3, lm_damping=1e-6)]
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-4, priority=posture_priority)
    limits: list[qpik.constraints.Constraint] = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    if accel:
        limits.append(qc.JointAccelerationLimits(a_max=acceleration_limit(robot)))
    return qpik.Controller(robot, [*tracking, posture], limits), tracking


def hostile_targets(
    robot: qpik.Robot, rng: np.random.Generator, steps: int, current: list[np.ndarray]
) -> Iterator[np.ndarray | None]:
    """Per step the new target, or None to keep the last one; ``current[0]`` is the live q."""
    k = 0
    while k < steps:
        mode = MODES[rng.integers(len(MODES))]
        length = int(rng.integers(50, 400))
        for i in range(min(length, steps - k)):
            if mode == "jumping" or i == 0:
                yield _target(robot, rng, mode, current[0])
            else:
                yield None
        k += length


def _target(robot: qpik.Robot, rng: np.random.Generator, mode: str, q: np.ndarray) -> np.ndarray:
    if mode in ("reachable", "jumping", "at limits"):
        return robot.fk(random_q(robot, rng, at_limits=mode == "at limits"))
    T = robot.fk(q)
    if mode == "unreachable":
        T[:3, 3] += rng.normal(0.0, 1.0, 3)
    elif mode == "far":
        direction = rng.normal(size=3)
        T[:3, 3] += 20.0 * direction / np.linalg.norm(direction)
    return T


def timed_step(controller: qpik.Controller, q: np.ndarray, counts: Counts, failed: bool) -> np.ndarray | None:
    """One step, timed into ``counts``; an exception is counted by type (raw when it is not
    a qpik error, unrecovered when the step before failed too) and gives None."""
    start = time.perf_counter()
    try:
        qd = controller.step(q, DT)
    except Exception as exc:
        counts.seconds += time.perf_counter() - start
        counts.exceptions[type(exc).__name__] += 1
        counts.raw += not isinstance(exc, qpik.QpikError)
        counts.unrecovered += failed
        counts.steps += 1
        return None
    counts.seconds += time.perf_counter() - start
    return qd


def soak(
    controller: qpik.Controller, tracking: list[qpik.tasks.PoseTask], report: Report, steps: int, seed: int
) -> Report:
    """Run ``steps`` hostile steps with ``controller`` and fill ``report``."""
    robot = controller.robot
    rng = np.random.default_rng(seed)
    controller.reset()
    q = random_q(robot, rng, at_limits=True)
    live = [q]
    a_max = acceleration_limit(robot)
    previous = np.zeros(robot.n)
    failed = False
    for T in hostile_targets(robot, rng, steps, live):
        if T is not None:
            for task in tracking:
                task.set_target(T)
        qd = timed_step(controller, q, report, failed)
        failed = qd is None
        if qd is None:
            continue
        q = robot.integrate(q, qd, DT)
        report.position = max(report.position, float(np.max(q - robot.q_max)), float(np.max(robot.q_min - q)))
        report.velocity = max(report.velocity, float(np.max(np.abs(qd) - robot.v_max)))
        if report.accel:
            report.acceleration = max(report.acceleration, float(np.max(np.abs(qd - previous) / DT - a_max)))
        previous = qd
        live[0] = q
        report.steps += 1
    return report


def run(
    robot_name: str, hierarchy: str, accel: bool, backends: tuple[str, ...], steps: int, seed: int = 0
) -> list[Report]:
    """Every backend on one (robot, hierarchy, accel) combination, the same targets for each."""
    robot = make_robot(robot_name)
    controller, tracking = build(robot, hierarchy, accel)
    reports = []
    for backend in backends:
        controller.solver = backend
        reports.append(soak(controller, tracking, Report(robot_name, backend, hierarchy, accel), steps, seed))
    return reports


def _row(r: Report) -> str:
    exceptions = ", ".join(f"{name} {count}" for name, count in r.exceptions.most_common()) or "—"
    mean = r.seconds / max(r.steps, 1) * 1e6
    return (
        f"| {r.robot:<12} | {r.backend:<18} | {r.hierarchy:<8} | {'yes' if r.accel else 'no':<5} | "
        f"{r.steps:>7} | {exceptions:<28} | {r.raw:>3} | {r.unrecovered:>11} | {max(r.position, 0):>8.1e} | "
        f"{max(r.velocity, 0):>8.1e} | {max(r.acceleration, 0):>8.1e} | {mean:>6.1f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=ROBOTS)
    parser.add_argument("--backends", nargs="+", default=list(BACKENDS))
    parser.add_argument("--mpc", action="store_true", help="soak qpik.MPC instead (see mpc_soak)")
    parser.add_argument(
        "--collision", action="store_true", help="soak CollisionAvoidance instead (see collision_soak)"
    )
    args = parser.parse_args()
    if args.mpc:
        mpc_main(args.robots, args.steps if args.steps != 100_000 else 2000, args.jobs)
        return
    if args.collision:
        backends = args.backends if args.backends != list(BACKENDS) else list(COLLISION_BACKENDS)
        collision_main(args.robots, args.steps if args.steps != 100_000 else 20_000, args.jobs, backends)
        return
    print(f"Soak: {args.steps} steps per combination, dt = {DT * 1e3:g} ms\n")
    print(
        "| robot        | backend            | levels   | accel |   steps | exceptions                   "
        "| raw | unrecovered | q excess | v excess | a excess | µs/step |"
    )
    print("|" + "|".join("-" * w for w in (14, 20, 10, 7, 9, 30, 5, 13, 10, 10, 10, 9)) + "|")
    jobs = [
        (name, hierarchy, accel)
        for name in args.robots
        for hierarchy in HIERARCHIES
        for accel in (False, True)
    ]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(run, *job, tuple(args.backends), args.steps) for job in jobs]
        for future in futures:
            for report in future.result():
                print(_row(report), flush=True)


# -- the MPC soak ---------------------------------------------------------------------------------
#
#     python benchmarks/soak.py --mpc [--steps N] [--robots ...]
#
# Every robot × {rti, sqp} × {limits only, + collision (a static box in front of the arm and
# self-collision)} runs N MPC steps (N = 20, dt = 10 ms; default N steps 2000) against the
# hostile schedule above, plus "previews": a segment whose target comes as a set_reference
# running from the current pose to it. Per combination: exceptions by type (raw: not a qpik
# error), the worst excess of each limit over every stage of every plan and over the executed
# commands (rad, rad/s, rad/s²; the first stage's rate change against the last applied
# command), the least distance over the run by coal on the shapes (mm), relaxed and fallback
# steps, and the step time's median, p99 and max.

MPC_DT, MPC_HORIZON = 0.01, 20
MPC_MODES = (*MODES, "previews")


@dataclass
class MPCReport:
    """What one MPC combination did."""

    robot: str
    method: str
    collision: bool
    steps: int = 0
    exceptions: Counter[str] = field(default_factory=Counter)
    raw: int = 0
    plan: np.ndarray = field(default_factory=lambda: np.zeros(3))  # worst excess q, v, a over plans
    executed: np.ndarray = field(default_factory=lambda: np.zeros(3))  # and over executed commands
    closest: float = np.inf  # m, the referee's least margin over min_distance (collision runs)
    relaxed: int = 0
    softened: int = 0
    fallback: int = 0
    late: int = 0  # steps past their time budget + qpik.mpc.budget.TIME_MARGIN
    times: list[float] = field(default_factory=list)


def mpc_build(
    robot: qpik.Robot, method: str, collision: bool, time_budget: float | str | None = "default"
) -> tuple[qpik.MPC, qpik.tasks.FrameTask, qc.CollisionAvoidance | None]:
    """An MPC of one combination, its tracking task and (with collision) its collision
    constraint: a static box just beyond the tool's neutral position, and self-collision.
    ``time_budget`` is the MPC's (None: none, so that a run does not depend on the
    machine's speed)."""
    track = qpik.tasks.FrameTask(position_weight=1.0, orientation_weight=0.3)
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3)
    limits: list[qc.Constraint] = [
        qc.JointPositionLimits(),
        qc.JointVelocityLimits(),
        qc.JointAccelerationLimits(a_max=acceleration_limit(robot)),
    ]
    avoid = None
    if collision:
        tool = robot.fk(robot.q_neutral)[:3, 3]
        centre = tool * (1.0 + 0.3 / max(float(np.linalg.norm(tool)), 1e-3))
        box = qpik.collision.Obstacle(
            qpik.collision.Box([0.1, 0.3, 0.2]), pose=qpik.spatial.translation(centre)
        )
        avoid = qc.CollisionAvoidance([box], self_collision=True, min_distance=0.01, on_infeasible="relax")
        limits.append(avoid)
    mpc = qpik.MPC(
        robot,
        [track, posture],
        limits,
        horizon=MPC_HORIZON,
        dt=MPC_DT,
        method=method,  # type: ignore[arg-type]
        time_budget=time_budget,  # type: ignore[arg-type]
    )
    return mpc, track, avoid


def plan_excess(robot: qpik.Robot, mpc: qpik.MPC, q: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """The worst excess (q, v, a) of the last plan over its limits, relative to them (1 where a
    limit is below 1): positions on every state (a start past a limit may stay), rates on every
    input, rate changes between consecutive inputs, the first against ``previous``."""
    plan, a = mpc.plan, acceleration_limit(robot)
    lo, hi = np.minimum(robot.q_min, q), np.maximum(robot.q_max, q)
    scale_q = np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
    position = np.max(np.maximum(plan.q - hi, lo - plan.q) / scale_q)
    velocity = np.max((np.abs(plan.qd) - robot.v_max) / np.maximum(1.0, robot.v_max))
    change = np.abs(np.diff(np.vstack([previous, plan.qd]), axis=0)) / MPC_DT
    acceleration = np.max((change - a) / np.maximum(1.0, a))
    return np.array([position, velocity, acceleration])


def mpc_soak(
    robot_name: str,
    method: str,
    collision: bool,
    steps: int,
    seed: int = 0,
    time_budget: float | str | None = "default",
) -> MPCReport:
    """Run ``steps`` hostile MPC steps of one combination (``time_budget``: see
    :func:`mpc_build`)."""
    robot = make_robot(robot_name)
    report = MPCReport(robot_name, method, collision)
    mpc, track, box = mpc_build(robot, method, collision, time_budget)
    referee = None if box is None else referee_distances(robot, box)
    rng = np.random.default_rng(seed)
    q = np.clip(robot.q_neutral + rng.normal(0, 0.05, robot.n), *_bounded(robot))
    previous = np.zeros(robot.n)
    k = 0
    while k < steps:
        mode = MPC_MODES[rng.integers(len(MPC_MODES))]
        length = min(int(rng.integers(50, 300)), steps - k)
        for i in range(length):
            if mode == "jumping" or i == 0:
                target = _target(robot, rng, "reachable" if mode == "previews" else mode, q)
                track.set_target(target)
                if mode == "previews":
                    start = robot.fk(q)
                    poses = []
                    for s in range(1, MPC_HORIZON + 1):
                        pose = target.copy()
                        pose[:3, 3] = start[:3, 3] + (target[:3, 3] - start[:3, 3]) * s / MPC_HORIZON
                        poses.append(pose)
                    mpc.set_reference(track, poses)
                else:
                    mpc.clear_reference(track)
            begin = time.perf_counter()
            try:
                qd = mpc.step(q)
            except Exception as exc:
                report.times.append(time.perf_counter() - begin)
                report.exceptions[type(exc).__name__] += 1
                report.raw += not isinstance(exc, qpik.QpikError)
                report.steps += 1
                mpc.reset()
                previous = np.zeros(robot.n)
                continue
            report.times.append(time.perf_counter() - begin)
            report.late += report.times[-1] > (mpc.time_budget or np.inf) + TIME_MARGIN
            report.plan = np.maximum(report.plan, plan_excess(robot, mpc, q, previous))
            report.relaxed += mpc.last.relaxed
            report.softened += mpc.last.softened
            report.fallback += bool(mpc.last.fallback)
            q_next = robot.integrate(q, qd, MPC_DT)
            executed = np.array(
                [
                    np.max(
                        np.maximum(q_next - np.maximum(robot.q_max, q), np.minimum(robot.q_min, q) - q_next)
                    ),
                    np.max(np.abs(qd) - robot.v_max),
                    np.max(np.abs(qd - previous) / MPC_DT - acceleration_limit(robot)),
                ]
            )
            report.executed = np.maximum(report.executed, executed)
            q, previous = q_next, qd
            if referee is not None:
                report.closest = min(report.closest, float(referee(q)))
            report.steps += 1
        k += length
    return report


def referee_margins(robot: qpik.Robot, avoid: qc.CollisionAvoidance) -> Callable[[np.ndarray], np.ndarray]:
    """q → each pair ``avoid`` watches, its margin (m) over its own minimum distance: its
    distance by coal on qpik's shapes (tests/referee.py, the independent referee) less that
    minimum, negative inside it."""
    root = str(Path(__file__).resolve().parents[1])
    if root not in sys.path:
        sys.path.insert(0, root)
    from tests.referee import least_allowed, pair_distances

    pairs = avoid.pairs(robot)
    allowed = least_allowed(pairs, avoid.min_distance)
    return lambda q: pair_distances(robot, pairs, q) - allowed


def referee_distances(robot: qpik.Robot, avoid: qc.CollisionAvoidance) -> Callable[[np.ndarray], float]:
    """q → the least margin (m) over the pairs ``avoid`` watches (:func:`referee_margins`)."""
    margins = referee_margins(robot, avoid)
    return lambda q: float(np.min(margins(q)))


def _mpc_row(r: MPCReport) -> str:
    exceptions = ", ".join(f"{name} {count}" for name, count in r.exceptions.most_common()) or "—"
    t = np.array(r.times) * 1e3
    closest = f"{r.closest * 1e3:8.2f}" if np.isfinite(r.closest) else "       —"
    return (
        f"| {r.robot:<12} | {r.method:<4} | {'yes' if r.collision else 'no':<9} | {r.steps:>6} | "
        f"{exceptions:<24} | {r.raw:>3} | {' '.join(f'{max(x, 0):.0e}' for x in r.plan):<17} | "
        f"{' '.join(f'{max(x, 0):.0e}' for x in r.executed):<17} | {closest} | {r.relaxed:>5} | "
        f"{r.fallback:>5} | {r.late:>4} | {np.median(t):6.2f} | {np.percentile(t, 99):6.2f} | "
        f"{t.max():7.2f} |"
    )


def mpc_main(robots: list[str], steps: int, jobs: int) -> None:
    print(f"MPC soak: {steps} steps per combination, N = {MPC_HORIZON}, dt = {MPC_DT * 1e3:g} ms")
    print("excess: relative over every plan's stages (q v a) and absolute over executed commands")
    print(f"fallb: steps that fell back at the time budget; late: steps past it + {TIME_MARGIN * 1e3:g} ms\n")
    print(
        "| robot        | meth | collision |  steps | exceptions               | raw | plan excess q v a "
        "| executed q v a    | d-ds  mm | relax | fallb | late | med ms | p99 ms |  max ms |"
    )
    print("|" + "|".join("-" * w for w in (14, 6, 11, 8, 26, 5, 19, 19, 10, 7, 7, 6, 8, 8, 9)) + "|")
    combos = [
        (name, method, collision)
        for name in robots
        for method in ("rti", "sqp")
        for collision in (False, True)
    ]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for report in pool.map(mpc_soak, *zip(*combos, strict=True), [steps] * len(combos)):
            print(_mpc_row(report), flush=True)


# -- the collision soak ---------------------------------------------------------------------------
#
#     python benchmarks/soak.py --collision [--steps N] [--robots ...] [--backends ...]
#
# Every robot × {without, with acceleration limits} × {a static ball, a ball drifting at up to
# 0.2 m/s moved by set_pose alone (its twist estimated), the same with its twist given, no
# obstacle} × {weighted, posture at priority 1} × {daqp, proxsuite} runs N steps (dt = 4 ms;
# default N 20,000) of the hostile schedule above with CollisionAvoidance against a box and the
# ball (but for the last scene) and self-collision (min_distance 10 mm; on_infeasible="relax"
# with acceleration limits, where a fast arm can be past braking for several pairs at once;
# "raise" without). Per
# combination: exceptions by type (raw: not a qpik error), exceptions followed by another
# failing step, softened and relaxed steps, coal's least margin over each pair's own
# minimum distance (mm; negative inside it) and over the pairs with an obstacle alone (how near
# the arm came to them), how much deeper than at the start any pair
# went (a pair that starts inside may stay), the most any pair went deeper in ten steps
# none of which said it was softened or relaxed ("silent"), the worst excess of a command
# over the acceleration limits (rad/s², accel runs) and the mean µs per step.


@dataclass
class CollisionReport(Counts):
    """What one collision combination did."""

    robot: str
    accel: bool
    scene: str
    hierarchy: str = "weighted"
    backend: str = "daqp"
    softened: int = 0
    relaxed: int = 0
    closest: float = np.inf  # m: the referee's least margin over the pairs' own minimum
    obstacle: float = np.inf  # m: the same over the pairs with an obstacle alone (how near it came)
    deeper: float = 0.0  # m: the most any pair went deeper than it started (0 for one outside)
    silent: float = 0.0  # m: the most any pair went deeper in 10 steps that said nothing
    acceleration: float = -np.inf  # rad/s²: the worst excess of a command over the limits


def collision_soak(
    robot_name: str,
    accel: bool,
    scene: str,
    steps: int,
    hierarchy: str = "weighted",
    backend: str = "daqp",
    seed: int = 0,
) -> CollisionReport:
    """Run ``steps`` hostile steps of one collision combination; ``scene`` is one of
    :data:`SCENES`."""
    robot = make_robot(robot_name)
    report = CollisionReport(robot_name, accel, scene, hierarchy, backend)
    tool = robot.fk(robot.q_neutral)[:3, 3]
    reach = max(float(np.linalg.norm(tool)), 0.2)
    box = qpik.collision.Obstacle(
        qpik.collision.Box([0.1, 0.3, 0.2]), pose=qpik.spatial.translation(tool * 1.5), name="box"
    )
    centre = np.array([0.0, 0.6 * reach, 0.5 * reach])
    ball = qpik.collision.Obstacle(
        qpik.collision.Sphere(0.08), pose=qpik.spatial.translation(centre), name="ball"
    )
    relax = "relax" if accel else "raise"
    obstacles = [] if scene == "self only" else [box, ball]
    avoid = qc.CollisionAvoidance(obstacles, self_collision=True, min_distance=0.01, on_infeasible=relax)
    controller, tracking = build(robot, hierarchy, accel)
    controller.add_constraint(avoid)
    controller.solver = backend
    margins = referee_margins(robot, avoid)
    with_obstacle = np.array([isinstance(p.b, qpik.collision.Obstacle) for p in avoid.pairs(robot)], bool)
    rng = np.random.default_rng(seed)
    q = np.clip(robot.q_neutral + rng.normal(0, 0.05, robot.n), *_bounded(robot))
    inside = np.minimum(margins(q), 0.0)  # a pair that starts inside may stay, not go deeper
    depth, said = np.zeros_like(inside), False  # each pair's depth past its start, at the last check
    a_max, previous = acceleration_limit(robot), np.zeros(robot.n)
    live, failed = [q], False
    for k, T in enumerate(hostile_targets(robot, rng, steps, live)):
        if T is not None:
            for task in tracking:
                task.set_target(T)
        if scene in ("drifting", "with twist"):  # at most 0.2 m/s, never outrunning the arm
            t = k * DT
            drift = 0.15 * reach * np.array([np.sin(0.9 * t), np.cos(1.3 * t) - 1.0, 0.0])
            speed = 0.15 * reach * np.array([0.9 * np.cos(0.9 * t), -1.3 * np.sin(1.3 * t), 0.0])
            twist = np.r_[speed, 0.0, 0.0, 0.0] if scene == "with twist" else None
            ball.set_pose(qpik.spatial.translation(centre + drift), twist=twist)
        if k % 10 == 0 and with_obstacle.size:  # the arm and the ball at the same instant (the referee
            # costs far more than a step); a robot without pairs (a planar arm alone) has none to judge
            margin = margins(q)
            report.closest = min(report.closest, float(margin.min()))
            report.obstacle = min(report.obstacle, float(margin.min(where=with_obstacle, initial=np.inf)))
            report.deeper = max(report.deeper, float(np.max(inside - margin)))
            now = np.maximum(inside - margin, 0.0)
            if not said:
                report.silent = max(report.silent, float(np.max(now - depth)))
            depth, said = now, False
        qd = timed_step(controller, q, report, failed)
        failed = qd is None
        if qd is None:
            said = True
            continue
        report.softened += controller.last.softened
        report.relaxed += controller.last.relaxed
        said |= controller.last.softened or controller.last.relaxed
        if accel:
            report.acceleration = max(report.acceleration, float(np.max(np.abs(qd - previous) / DT - a_max)))
        previous = qd
        q = robot.integrate(q, qd, DT)
        live[0] = q
        report.steps += 1
    return report


def _collision_row(r: CollisionReport) -> str:
    exceptions = ", ".join(f"{name} {count}" for name, count in r.exceptions.most_common()) or "—"
    mean = r.seconds / max(r.steps, 1) * 1e6
    accel = f"{max(r.acceleration, 0.0):.1e}" if r.accel else "—"
    return (
        f"| {r.robot:<12} | {'yes' if r.accel else 'no':<5} | {r.scene:<10} | {r.hierarchy:<8} | "
        f"{r.backend:<9} | "
        f"{r.steps:>7} | {exceptions:<28} | {r.raw:>3} | {r.unrecovered:>11} | {r.softened:>8} | "
        f"{r.relaxed:>7} | {r.closest * 1e3:>9.2f} | {r.obstacle * 1e3:>9.2f} | "
        f"{r.deeper * 1e3:>9.3f} | {r.silent * 1e3:>9.3f} | "
        f"{accel:>8} | {mean:>7.1f} |"
    )


def collision_main(robots: list[str], steps: int, jobs: int, backends: list[str]) -> None:
    print(f"Collision soak: {steps} steps per combination, dt = {DT * 1e3:g} ms, min_distance 10 mm")
    print("margin: coal's least distance over each pair's own minimum, every 10th step (mm);")
    print("obstacle: the same over the pairs with an obstacle (mm; how near the arm came);")
    print("deeper: how much further in than it started any pair went (mm); silent: the most")
    print("in 10 steps none of which was softened or relaxed (mm); a excess: rad/s²\n")
    print(
        "| robot        | accel | scene      | levels   | backend   |   steps | exceptions                   "
        "| raw | unrecovered | softened | relaxed | margin mm | obstacle  | deeper mm | silent mm "
        "| a excess | µs/step |"
    )
    widths = (14, 7, 12, 10, 11, 9, 30, 5, 13, 10, 9, 11, 11, 11, 11, 10, 9)
    print("|" + "|".join("-" * w for w in widths) + "|")
    combos = list(
        itertools.product(robots, (False, True), SCENES, [steps], ("weighted", "2 levels"), backends)
    )
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for report in pool.map(collision_soak, *zip(*combos, strict=True)):
            print(_collision_row(report), flush=True)


if __name__ == "__main__":
    main()
