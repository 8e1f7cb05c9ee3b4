"""Collision avoidance in the situations that used to stop it: pairs inside the margin, the
second-order re-pass, acceleration limits, obstacles moving without a twist or appearing
inside the margin, a NaN written into a live view; and a short soak. Distances are judged
by coal (tests/referee.py)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import qpik
from qpik.collision import Box, Obstacle, Sphere
from qpik.constraints import (
    CollisionAvoidance,
    JointAccelerationLimits,
    JointPositionLimits,
    JointVelocityLimits,
)
from qpik.spatial import translation
from tests.conftest import requires_compiler
from tests.referee import coal, least_allowed, pair_distances
from tests.test_convex_native import _ur10, needs_ur10

pytestmark = [
    requires_compiler,
    pytest.mark.skipif(coal is None, reason="coal (the referee) is not installed"),
]
TOLERANCE = 1e-4  # m below a pair's minimum that the referee accepts


def _controller(robot: qpik.Robot, avoid: CollisionAvoidance, *extra: qpik.constraints.Constraint):
    frame = qpik.tasks.FrameTask("tool", position_weight=1.0, orientation_weight=0.5)
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3)
    limits = [JointPositionLimits(), JointVelocityLimits(), *extra, avoid]
    return frame, qpik.Controller(robot, [frame, posture], limits)


def _deepest(robot: qpik.Robot, avoid: CollisionAvoidance, q: np.ndarray) -> np.ndarray:
    """How far (m) each watched pair is inside its own minimum distance (0 when outside)."""
    pairs = avoid.pairs(robot)
    return np.maximum(least_allowed(pairs, avoid.min_distance) - pair_distances(robot, pairs, q), 0.0)


def test_a_self_pair_inside_the_margin_does_not_stop_a_sweep_through_obstacles() -> None:
    """The Panda's link1–link3 capsules start 16 mm apart under a 20 mm margin: a sweep of
    ±0.35 m through a box and a ball runs without an exception, no pair ever goes deeper
    than it started, and the rest hold the margin."""
    robot = qpik.robots.panda()
    box = Obstacle(Box([0.1, 0.4, 0.1]), translation(np.array([0.55, 0.0, 0.45])), name="box")
    ball = Obstacle(Sphere(0.06), translation(np.array([0.4, 0.3, 0.6])), name="ball")
    avoid = CollisionAvoidance([box, ball], self_collision=True, min_distance=0.02)
    frame, controller = _controller(robot, avoid)
    q, dt = robot.q_neutral.copy(), 0.005
    start = robot.fk(q)
    allowed = _deepest(robot, avoid, q) + TOLERANCE  # a pair inside may not go deeper
    assert allowed.max() > 3e-3  # the reproduction: a pair does start inside
    for k in range(1200):
        target = start.copy()
        target[:3, 3] += [0.1, 0.35 * np.sin(2.0 * k * dt), 0.0]
        frame.set_target(target)
        q = robot.integrate(q, controller.step(q, dt), dt)
        if k % 10 == 0:
            assert np.all(_deepest(robot, avoid, q) <= allowed)


@needs_ur10
def test_the_ur10_starts_beside_pairs_that_are_always_inside_the_margin() -> None:
    """UR10 meshes with a 20 mm margin: base–upper arm and the wrists sit 19 mm apart
    everywhere; they keep their own floor, and an ordinary start steps."""
    robot = _ur10()
    avoid = CollisionAvoidance([], self_collision=True, min_distance=0.02)
    floors = {p.name: p.floor for p in avoid.pairs(robot) if p.floor is not None}
    assert floors and all(0.0 < f < 0.02 for f in floors.values())
    task = qpik.tasks.FrameTask("tool0", orientation_weight=0.1)
    q = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    task.set_target(robot.fk(q) @ translation(np.array([0.1, 0.1, 0.0])))
    controller = qpik.Controller(robot, [task], [JointPositionLimits(), JointVelocityLimits(), avoid])
    for _ in range(100):
        q = robot.integrate(q, controller.step(q, 0.005), 0.005)
    assert np.all(_deepest(robot, avoid, q) <= TOLERANCE)


def _ur5e_scene() -> tuple[qpik.Robot, Obstacle, Obstacle]:
    box = Obstacle(Box([0.1, 0.3, 0.2]), translation(np.array([0.45, 0.0, 0.35])), name="box")
    ball = Obstacle(Sphere(0.08), translation(np.array([0.0, 0.45, 0.4])), name="ball")
    return qpik.robots.ur5e(), box, ball


def test_the_second_order_pass_never_asks_more_than_the_joints_can_give() -> None:
    """UR5e at a configuration 10.24 mm from contact where the re-pass used to ask 2.05
    m/s of a row the joints can move at 1.65 m/s: every step there solves, and moves."""
    robot, box, ball = _ur5e_scene()
    q0 = np.array([2.46640998, 5.25174141, 1.39496472, -6.27602392, 3.1488599, 3.74147056])
    target = np.array(
        [
            [0.5457, 0.7638, -0.3446, 0.4272],
            [0.5849, -0.0528, 0.8094, 0.0487],
            [0.6000, -0.6432, -0.4756, 0.3390],
        ]
    )
    U, _, Vt = np.linalg.svd(target[:, :3])
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = U @ Vt, target[:, 3]
    avoid = CollisionAvoidance([box, ball], min_distance=0.01)
    frame, controller = _controller(robot, avoid)
    frame.set_target(pose)
    for _ in range(20):  # the same q, steps in a row: each solves
        controller.step(q0, 0.005)
    q = q0.copy()
    for _ in range(200):
        q = robot.integrate(q, controller.step(q, 0.005), 0.005)
        assert np.all(_deepest(robot, avoid, q) <= TOLERANCE)


@pytest.mark.parametrize("on_infeasible", ["raise", "relax"])
def test_acceleration_limits_stop_the_arm_at_the_margin(on_infeasible: str) -> None:
    """UR5e at 1 rad/s and 4 rad/s² driven at a target under a box: the rows let it approach
    only as fast as it can brake, so no step is infeasible and the margin holds."""
    robot, box, _ = _ur5e_scene()
    avoid = CollisionAvoidance([box], min_distance=0.01, on_infeasible=on_infeasible)  # type: ignore[arg-type]
    task = qpik.tasks.FrameTask("tool", orientation_weight=0.0)
    task.set_target(translation(np.array([0.45, 0.0, 0.1])))
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3)
    limits = [JointPositionLimits(), JointVelocityLimits(1.0), JointAccelerationLimits(4.0), avoid]
    controller = qpik.Controller(robot, [task, posture], limits)
    q, qd_prev, dt = robot.q_neutral.copy(), np.zeros(6), 0.005
    for _ in range(400):
        qd = controller.step(q, dt)
        assert np.all(np.abs(qd - qd_prev) <= 4.0 * dt + 1e-9)  # the acceleration limit holds
        assert not controller.last.relaxed
        qd_prev, q = qd, robot.integrate(q, qd, dt)
        assert np.all(_deepest(robot, avoid, q) <= TOLERANCE)


def _ball_run(speed: float, twist: bool) -> float:
    """A ball driven at ``speed`` (m/s) through the Panda's hand; the least referee distance."""
    robot = qpik.robots.panda()
    q = robot.q_neutral.copy()
    start = robot.fk(q)[:3, 3] + np.array([0.4, 0.0, 0.0])
    ball = Obstacle(Sphere(0.05), translation(start), name="ball")
    avoid = CollisionAvoidance([ball], self_collision=False, min_distance=0.02, on_infeasible="relax")
    frame, controller = _controller(robot, avoid)
    frame.set_target(robot.fk(q))
    pairs, dt, least = avoid.pairs(robot), 0.005, np.inf
    for k in range(200):
        velocity = np.array([-speed, 0.0, 0.0])
        ball.set_pose(
            translation(start + velocity * k * dt), np.r_[velocity, 0.0, 0.0, 0.0] if twist else None
        )
        q = robot.integrate(q, controller.step(q, dt), dt)
        least = min(least, float(pair_distances(robot, pairs, q).min()))
    return least


@pytest.mark.parametrize("speed", [0.3, 0.5, 1.0])
def test_an_obstacle_moved_without_a_twist_is_seen_coming(speed: float) -> None:
    """A ball moved by set_pose alone holds the same least distance (1 mm) as one given its
    twist."""
    assert abs(_ball_run(speed, twist=False) - _ball_run(speed, twist=True)) < 1e-3


@pytest.mark.parametrize("inside", [0.005, 0.01, 0.02])
def test_an_obstacle_that_appears_inside_the_margin_is_left_within_half_a_second(inside: float) -> None:
    robot = qpik.robots.panda()
    q = robot.q_neutral.copy()
    hand = robot.fk(q)[:3, 3]
    ball = Obstacle(Sphere(0.05), translation(hand + np.array([0.3, 0.0, 0.0])), name="ball")
    avoid = CollisionAvoidance([ball], self_collision=False, min_distance=0.03)
    frame, controller = _controller(robot, avoid)
    frame.set_target(robot.fk(q))
    pairs = avoid.pairs(robot)
    centre = hand + np.array([0.3, 0.0, 0.0])
    for _ in range(20):  # slide the ball along x until the closest pair is `inside` the margin
        centre[0] -= float(pair_distances(robot, pairs, q).min()) - (0.03 - inside)
        ball.set_pose(translation(centre), np.zeros(6))
    assert float(pair_distances(robot, pairs, q).min()) == pytest.approx(0.03 - inside, abs=1e-6)
    dt = 0.005
    for _ in range(int(0.5 / dt)):
        q = robot.integrate(q, controller.step(q, dt), dt)
    assert float(pair_distances(robot, pairs, q).min()) >= 0.03 - TOLERANCE


@pytest.mark.parametrize(("name", "index"), [("pose", 3), ("twist", 1)])
def test_a_nan_written_into_a_live_view_is_named(name: str, index: int) -> None:
    robot = qpik.robots.panda()
    ball = Obstacle(Sphere(0.05), translation(np.array([0.5, 0.0, 0.5])), name="ball")
    frame, controller = _controller(robot, CollisionAvoidance([ball]))
    frame.set_target(robot.fk(robot.q_neutral))
    controller.step(robot.q_neutral, 0.01)
    ball.parameters[name][index] = np.nan
    with pytest.raises(qpik.InvalidInputError, match=rf"ball.*parameters\['{name}'\]"):
        controller.step(robot.q_neutral, 0.01)
    ball.parameters[name][index] = 0.0 if name == "twist" else 0.5
    controller.step(robot.q_neutral, 0.01)  # and the next step works


SOAK_STEPS = 600
SOAK_CASES = [(False, "static"), (False, "drifting"), (True, "static"), (True, "drifting")]


@pytest.mark.parametrize(
    ("name", "accelerations", "motion"),
    [(*robot, *case) for robot, case in itertools.product([("panda",), ("ur5e",)], SOAK_CASES)],
)
def test_a_short_collision_soak(name: str, accelerations: bool, motion: str) -> None:
    """Hostile targets (jumps, out of reach) through a box and a ball: the ball static or
    drifting slower than the arm can retreat and moved without a twist, with and without
    acceleration limits (the arm at full speed, which must accelerate away from the
    drifting ball): no exception, the referee's distance never below each pair's minimum
    − 0.1 mm."""
    robot = qpik.robots.BUILTIN[name]()
    _, box, ball = _ur5e_scene()
    extra = [JointAccelerationLimits(8.0)] if accelerations else []
    # at full speed under acceleration limits an arm can be past braking for several pairs
    # at once: there it brakes as hard as it may (relax); without them nothing may raise
    avoid = CollisionAvoidance(
        [box, ball], min_distance=0.01, on_infeasible="relax" if accelerations else "raise"
    )
    frame, controller = _controller(robot, avoid, *extra)
    rng = np.random.default_rng([len(name), accelerations, len(motion)])
    q, start, dt = robot.q_neutral.copy(), robot.fk(robot.q_neutral), 0.005
    centre = ball.pose[:3, 3]
    allowed = _deepest(robot, avoid, q) + TOLERANCE
    failures: list[str] = []
    for k in range(SOAK_STEPS):
        if k % 60 == 0:
            target = start.copy()
            target[:3, 3] = rng.uniform([-0.3, -0.7, -0.1], [1.0, 0.7, 1.0])
            frame.set_target(target)
        if motion == "drifting":
            ball.set_pose(
                translation(centre + 0.1 * np.array([np.sin(k * dt), np.cos(1.3 * k * dt) - 1.0, 0.0]))
            )
        if k % 5 == 0:  # the arm and the ball at the same instant
            assert np.all(_deepest(robot, avoid, q) <= allowed)
        try:
            qd = controller.step(q, dt)
        except qpik.QpikError as exc:
            failures.append(f"step {k}: {exc!r}")
            continue
        q = robot.integrate(q, qd, dt)
    assert not failures, failures[:3]
