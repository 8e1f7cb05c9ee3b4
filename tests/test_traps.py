"""The traps a new user fell into, each made loud or fixed: limits that bounded nothing,
robot attributes that changed behind a controller's back, a log that held one value."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik import tasks

DT = 0.01


def test_a_robot_without_acceleration_limits_asks_for_them() -> None:
    robot = qpik.robots.ur5e()
    assert np.all(np.isinf(robot.a_max))
    posture = tasks.PostureTask(robot.q_neutral + 1.0)
    with pytest.raises(qpik.InvalidInputError, match=r"no acceleration limit.*pass a_max"):
        qpik.Controller(robot, [posture], [qc.JointAccelerationLimits()])
    with pytest.raises(qpik.InvalidInputError, match="a_max"):
        qpik.MPC(robot, [posture], [qc.JointAccelerationLimits()], horizon=5)
    # given explicitly, or on the robot, the limit holds from rest
    for arm, limit in (
        (robot, qc.JointAccelerationLimits(5.0)),
        (robot.with_limits(a_max=5.0), qc.JointAccelerationLimits()),
    ):
        controller = qpik.Controller(arm, [posture], [limit])
        assert np.max(np.abs(controller.step(arm.q_neutral, DT))) <= 5.0 * DT + 1e-9


def test_robot_limits_are_read_only_and_with_limits_makes_a_new_robot() -> None:
    robot = qpik.robots.panda()
    neutral = robot.q_neutral.copy()
    with pytest.raises(ValueError, match="read-only"):
        robot.q_neutral[0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        robot.q_max[0] = 1.0
    for name in ("q_min", "q_max", "v_max", "a_max", "q_neutral"):
        with pytest.raises(AttributeError, match=f"{name}.*with_limits"):
            setattr(robot, name, "abc")
    np.testing.assert_array_equal(robot.q_neutral, neutral)

    slow = robot.with_limits(v_max=0.5)
    np.testing.assert_array_equal(slow.v_max, np.full(7, 0.5))
    np.testing.assert_array_equal(robot.v_max, qpik.robots.panda().v_max)  # the original is unchanged
    assert len(slow.geometry) == len(robot.geometry)
    controller = qpik.Controller(slow, [tasks.PostureTask(neutral + 1.0)], [qc.JointVelocityLimits()])
    assert np.max(np.abs(controller.step(neutral, DT))) <= 0.5 + 1e-9
    upper = robot.q_max.copy()
    upper[3] = -2.5
    narrow = robot.with_limits(q_max=upper)
    assert narrow.q_neutral[3] <= -2.5  # moved inside the new limits
    with pytest.raises(qpik.InvalidInputError, match="v_max"):
        robot.with_limits(v_max=-1.0)
    with pytest.raises(qpik.InvalidInputError, match="v_max"):
        robot.with_limits(v_max=[1.0, 2.0])
    with pytest.raises(qpik.InvalidInputError, match="v_max"):
        robot.with_limits(v_max="abc")
    with pytest.raises(qpik.InvalidInputError, match="with_limits takes"):
        robot.with_limits(speed=1.0)


def test_last_holds_copies_a_log_can_keep() -> None:
    robot = qpik.robots.panda()
    task = tasks.FrameTask(robot.tip)
    task.set_target(qpik.spatial.translation([0.1, 0.0, 0.0]) @ robot.fk(robot.q_neutral))
    controller = qpik.Controller(robot, [task], [qc.JointVelocityLimits()])
    q, log = robot.q_neutral, []
    for _ in range(5):
        q = robot.integrate(q, controller.step(q, DT), DT)
        log.append(controller.last)
    errors = [info.errors[0] for info in log]
    assert len(set(errors)) == 5 and errors == sorted(errors, reverse=True)
    assert log[0] is not log[1]


def test_every_backend_solves_the_trivial_case() -> None:
    """The Panda's frame task at its current pose under position limits only: the answer
    is q̇ = 0. Clarabel gave 0.68 rad/s (the centre of the wide bounds: its cost is flat
    along the nullspace), or "not found" with tighter tolerances."""
    robot = qpik.robots.panda()
    backends = [
        "daqp",
        "proxsuite",
        "osqp",
        "qpoases",
        *(f"qpsolvers:{b}" for b in __import__("qpsolvers").available_solvers),
    ]
    rng = np.random.default_rng(0)
    for q in (robot.q_neutral, rng.uniform(robot.q_min, robot.q_max)):
        for solver in backends:
            task = tasks.FrameTask(robot.tip)
            task.set_target(robot.fk(q))
            controller = qpik.Controller(robot, [task], [qc.JointPositionLimits()], solver=solver)
            np.testing.assert_allclose(controller.step(q, DT), 0.0, atol=1e-6, err_msg=solver)
