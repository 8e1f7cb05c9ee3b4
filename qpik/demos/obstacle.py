r"""The obstacle scene: the Panda reaches for targets behind a box without touching it.

A :class:`~qpik.tasks.FrameTask` (the hand pointing down, orientation weighted
lightly) follows targets placed behind and beside a box; a
:class:`~qpik.tasks.PostureTask` at priority 1 keeps the elbow up in what the hand leaves free;
:class:`~qpik.constraints.CollisionAvoidance` keeps every capsule of the arm at least
``min_distance`` from the box and from the arm's other links; joint position and
velocity limits hold. The run records the distance to the box, the closest
self-distance, the tracking error and the time of every step, and for each target
whether the hand can be there at all without coming closer than ``min_distance``: the
position error of the best solution of :func:`qpik.solve_ik` under the same collision
constraint (``method="qp"``, a fixed budget of restarts). A target that is within reach
but not reached is one the controller, which only descends step by step, cannot go
around the box to.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from qpik import spatial
from qpik.collision import Box, Obstacle, PairDistances
from qpik.constraints import CollisionAvoidance, JointPositionLimits, JointVelocityLimits
from qpik.controller import Controller
from qpik.ik import solve_ik
from qpik.robot import Robot
from qpik.robots import panda
from qpik.tasks import FrameTask, PostureTask

BOX_CENTRE = (0.5, 0.0, 0.1)
BOX_SIZE = (0.12, 0.6, 0.2)  # a low wall in front of the arm
TARGETS = ((0.75, 0.0, 0.3), (0.75, 0.25, 0.3), (0.35, 0.4, 0.2), (0.75, -0.25, 0.25))  # m, 3 s each


@dataclass(frozen=True)
class ObstacleScene:
    """The scene's parts, as :func:`obstacle_scene` builds them."""

    robot: Robot
    controller: Controller
    hand: FrameTask  # its target: the hand pointing down at a point of TARGETS
    box: Obstacle
    avoid: CollisionAvoidance
    down: np.ndarray  # 3×3: the hand's orientation at the targets (as at q_neutral)

    def target(self, index: int) -> np.ndarray:
        """The pose of ``TARGETS[index]``, 4×4."""
        return spatial.transform(self.down, np.array(TARGETS[index]))


def obstacle_scene(min_distance: float = 0.01) -> ObstacleScene:
    """The Panda, the box, and the controller that reaches past it (module docstring)."""
    robot = panda()
    box = Obstacle(Box(BOX_SIZE), pose=spatial.translation(np.array(BOX_CENTRE)), name="box")
    avoid = CollisionAvoidance([box], self_collision=True, min_distance=min_distance)
    hand = FrameTask(orientation_weight=0.1)
    posture = PostureTask(robot.q_neutral, weight=1.0, gain=2.0, priority=1)
    controller = Controller(robot, [hand, posture], [JointPositionLimits(), JointVelocityLimits(), avoid])
    return ObstacleScene(robot, controller, hand, box, avoid, robot.fk(robot.q_neutral)[:3, :3])


@dataclass
class ObstacleRun:
    """Time series of one run (one row per step)."""

    robot: Robot
    min_distance: float
    t: np.ndarray
    to_box: np.ndarray  # m, the arm's least distance to the box
    to_self: np.ndarray  # m, the least distance between the arm's own watched pairs
    error: np.ndarray  # m, hand position error
    step_time: np.ndarray  # s, wall time of Controller.step
    pairs: int  # watched pairs
    reachable: np.ndarray  # m, per target: how close a collision-free IK solution puts the hand


def run_obstacle(steps_per_target: int = 300, dt: float = 0.01, min_distance: float = 0.01) -> ObstacleRun:
    """Run the scene: each target of :data:`TARGETS` for ``steps_per_target`` steps."""
    scene = obstacle_scene(min_distance)
    robot, controller, box = scene.robot, scene.controller, scene.box
    on_box = PairDistances(robot, [box], self_collision=False)
    on_self = PairDistances(robot, (), self_collision=True, min_distance=min_distance)
    q = robot.q_neutral.copy()
    rows: list[tuple[float, float, float, float]] = []
    for index, target in enumerate(TARGETS):
        scene.hand.set_target(scene.target(index))
        for _ in range(steps_per_target):
            start = time.perf_counter()
            qd = controller.step(q, dt)
            elapsed = time.perf_counter() - start
            q = robot.integrate(q, qd, dt)
            error = float(np.linalg.norm(robot.fk(q)[:3, 3] - np.array(target)))
            rows.append((float(on_box.values(q).min()), float(on_self.values(q).min()), error, elapsed))
    data = np.array(rows)
    reachable = [_nearest_collision_free(robot, box, target, min_distance) for target in TARGETS]
    return ObstacleRun(
        robot,
        min_distance,
        dt * np.arange(1, len(rows) + 1),
        data[:, 0],
        data[:, 1],
        data[:, 2],
        data[:, 3],
        len(scene.avoid.pairs(robot)),
        np.array(reachable),
    )


def _nearest_collision_free(
    robot: Robot, box: Obstacle, target: tuple[float, ...], min_distance: float
) -> float:
    """How far from ``target`` (m) the best IK solution that keeps ``min_distance`` from the
    box and between the arm's links puts the hand (0 when the target is within reach)."""
    avoid = CollisionAvoidance([box], self_collision=True, min_distance=min_distance)
    pose = spatial.translation(np.array(target))
    result = solve_ik(
        robot, pose, method="qp", constraints=[avoid], position_only=True, timeout=None, restarts=20, seed=0
    )
    return 0.0 if result.success else float(result.position_error)


def report(run: ObstacleRun) -> str:
    """A plain-text summary of a run."""
    micro = 1e6 * run.step_time
    ends = run.error.reshape(len(TARGETS), -1)[:, -1]
    held = run.to_box.min() >= run.min_distance - 1e-4 and run.to_self.min() >= run.min_distance - 1e-4
    lines = [
        f"{run.robot.name} reaching behind a box: {run.t.size} steps, {run.pairs} watched pairs",
        f"  closest to the box:  {run.to_box.min() * 1e3:.2f} mm "
        f"(min_distance {run.min_distance * 1e3:.0f} mm)",
        f"  closest to itself:   {run.to_self.min() * 1e3:.2f} mm",
        f"  minimum distance {'held' if held else 'NOT held'} at every step",
        "  hand error at the end of each target: " + ", ".join(f"{e * 1e3:.1f} mm" for e in ends),
        "  nearest a collision-free IK solution puts the hand: "
        + ", ".join(f"{e * 1e3:.1f} mm" for e in run.reachable),
        *_verdicts(run, ends),
        f"  step time: median {np.median(micro):.1f} µs, p99 {np.percentile(micro, 99):.1f} µs",
    ]
    return "\n".join(lines)


def _verdicts(run: ObstacleRun, ends: np.ndarray) -> list[str]:
    """A line for each target the hand did not reach (1 mm): out of reach, or not reached."""
    clearance = f"{run.min_distance * 1e3:.0f} mm"
    per_target = run.to_box.reshape(len(TARGETS), -1)[:, -1]
    lines = []
    for k, (end, nearest, to_box) in enumerate(zip(ends, run.reachable, per_target, strict=True), start=1):
        if end <= 1e-3:
            continue
        if nearest > 1e-3:
            lines.append(
                f"  target {k} is out of reach keeping {clearance}: the hand can come {nearest * 1e3:.1f} mm "
                f"close; the controller ended {end * 1e3:.1f} mm away"
            )
        else:
            where = "against the box, " if to_box <= run.min_distance + 1e-3 else ""
            lines.append(
                f"  target {k} is within reach keeping {clearance}, but not reached: the controller, "
                f"which only descends step by step, ended {where}{end * 1e3:.1f} mm short"
            )
    return lines
