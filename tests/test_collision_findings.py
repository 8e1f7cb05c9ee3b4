"""Collision avoidance's red-team findings, each as it was found: an obstacle shared by two
controllers, an arm spawned around a ball, a relaxed step's acceleration limits. Distances
are judged by coal (tests/referee.py)."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik.collision import Obstacle, Sphere
from qpik.spatial import translation
from tests.conftest import requires_compiler

pytestmark = requires_compiler

SPEED = 0.3  # m/s along -x, moved by set_pose alone at 100 Hz


def _estimates(robots: list[qpik.Robot], steps: int = 20) -> np.ndarray:
    """The ball's estimated x speed after each cycle in which every controller (one per
    robot, all reading the ball) stepped once."""
    ball = Obstacle(Sphere(0.05), pose=translation([1.0, 0.0, 0.4]), name="ball")
    arms = []
    for robot in robots:
        frame = qpik.tasks.FrameTask()
        frame.set_target(robot.fk(robot.q_neutral))
        avoid = qc.CollisionAvoidance([ball], self_collision=False)
        arms.append((robot, qpik.Controller(robot, [frame], [qc.JointVelocityLimits(), avoid])))
    qs = [robot.q_neutral.copy() for robot in robots]
    found = []
    for k in range(steps):
        ball.set_pose(translation([1.0 - SPEED * 0.01 * k, 0.0, 0.4]))
        for i, (robot, controller) in enumerate(arms):
            qs[i] = robot.integrate(qs[i], controller.step(qs[i], 0.01), 0.01)
        found.append(ball.twist[0])
    return np.array(found)


def test_an_obstacle_shared_by_two_controllers_gets_its_true_speed() -> None:
    """Each controller's step counted its dt on one shared clock, so a ball read by two
    arms was estimated at half its speed (-0.15 for -0.3 m/s); each keeps its own now."""
    alone = _estimates([qpik.robots.panda()])
    shared = _estimates([qpik.robots.panda(), qpik.robots.ur5e()])
    np.testing.assert_allclose(alone[1:], -SPEED, rtol=1e-9)
    np.testing.assert_allclose(shared[1:], -SPEED, rtol=1e-9)


class _Reader:
    """A stand-in for a controller's step hooks (weakly referenced by the obstacle)."""


def test_a_shared_obstacle_that_stops_falls_back_to_still() -> None:
    """The fallback to zero once it stops moving reads each controller's own clock too."""
    ball = Obstacle(Sphere(0.05), pose=translation([1.0, 0.0, 0.4]), name="ball")
    a, b = _Reader(), _Reader()
    for k in range(3):
        ball.set_pose(translation([1.0 - 0.003 * k, 0.0, 0.4]))
        ball.advance(0.01, a)
        ball.advance(0.01, b)
    assert ball.twist[0] == pytest.approx(-0.3)
    for _ in range(2):  # no move for twice the time between moves
        ball.advance(0.01, a)
        ball.advance(0.01, b)
    assert ball.twist[0] == pytest.approx(-0.3)
    ball.advance(0.01, a)
    assert not ball.twist.any()


def test_a_relaxed_box_keeps_the_acceleration_limits_it_can() -> None:
    """The Panda's joint 4 at 2 rad/s, 1 mm before its upper limit, a_max 0.5 rad/s²: no
    rate both stops it in time and keeps the acceleration limit, and ``relax`` used to drop
    that joint's whole acceleration bound (the task reversed it to -2.175 rad/s in 10 ms,
    417 rad/s²). Now it brakes as hard as the position limit needs (to the 0.1 rad/s that
    reaches the limit in the step), no harder, and every other joint keeps its limit."""
    robot = qpik.robots.panda()
    frame = qpik.tasks.FrameTask(position_weight=1.0, orientation_weight=0.5)
    frame.set_target(robot.fk(robot.q_neutral))
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits(), qc.JointAccelerationLimits(a_max=0.5)]
    controller = qpik.Controller(robot, [frame], limits, on_infeasible="relax")
    controller.step(robot.q_neutral, 0.01)
    q = robot.q_neutral.copy()
    q[3] = robot.q_max[3] - 0.001
    previous = np.zeros(robot.n)
    previous[3] = 2.0
    controller.problem.qd_prev[...] = previous
    qd = controller.step(q, 0.01)
    assert controller.last.relaxed
    assert qd[3] == pytest.approx(0.1, abs=1e-9)
    others = np.arange(robot.n) != 3
    assert np.all(np.abs(qd - previous)[others] <= 0.5 * 0.01 + 1e-12)
    assert robot.integrate(q, qd, 0.01)[3] <= robot.q_max[3] + 1e-12
