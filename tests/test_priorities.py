"""Strict priorities: a lower level never degrades a higher one; equal priorities trade off by weight."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from tests.conftest import requires_compiler

DT = 0.01


def _moving_target(robot: qpik.Robot, q: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """A target 1 cm from the tip at q, moving on a circle: small rates, room in the null space."""
    T = robot.fk(q)
    T[:3, 3] += 0.01 * np.array([np.cos(0.3 * k), np.sin(0.3 * k), 0.5])
    twist = np.r_[0.05 * np.array([-np.sin(0.3 * k), np.cos(0.3 * k), 0.0]), 0.0, 0.02, 0.0]
    return T, twist


@pytest.mark.parametrize("solver", ["daqp", "proxsuite", "osqp"])
@pytest.mark.parametrize("name", ["panda", "iiwa14"])
def test_posture_at_priority_1_leaves_tracking_untouched(name: str, solver: str) -> None:
    robot = qpik.robots.BUILTIN[name]()
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    alone_task = qpik.tasks.FrameTask(gain=20.0)
    both_task = qpik.tasks.FrameTask(gain=20.0)
    posture = qpik.tasks.PostureTask(robot.q_neutral + 0.4, weight=1.0, priority=1, gain=1.0)
    alone = qpik.Controller(robot, [alone_task], limits, solver=solver)
    both = qpik.Controller(robot, [both_task, posture], limits, solver=solver)
    rng = np.random.default_rng(0)
    moved = 0.0
    for k in range(40):
        q = robot.q_neutral + rng.normal(size=robot.n) * 0.2
        T, twist = _moving_target(robot, q, k)
        alone_task.set_target(T, twist)
        both_task.set_target(T, twist)
        qd_alone, qd_both = alone.step(q, DT), both.step(q, DT)
        J = robot.jacobian(q)
        np.testing.assert_allclose(J @ qd_both, J @ qd_alone, atol=1e-8 if solver == "daqp" else 1e-6)
        # what the posture added lies in the tracking task's null space
        np.testing.assert_allclose(J @ (qd_both - qd_alone), 0.0, atol=1e-8 if solver == "daqp" else 1e-6)
        moved = max(moved, float(np.linalg.norm(qd_both - qd_alone)))
    assert moved > 1e-2  # the posture task did act (in the null space)


def test_equal_priorities_trade_off_as_the_weights_say() -> None:
    robot = qpik.robots.panda()
    q = robot.q_neutral + 0.1
    T = robot.fk(q)
    T[:3, 3] += [0.02, -0.01, 0.03]
    track = qpik.tasks.FrameTask(position_weight=2.0, orientation_weight=0.5)
    track.set_target(T)
    q_ref = robot.q_neutral - 0.2
    posture = qpik.tasks.PostureTask(q_ref, weight=0.3)
    controller = qpik.Controller(robot, [track, posture])  # no constraints: closed form exists
    qd = controller.step(q, DT)
    # closed form: (Σ (Aᵀ W A + λ I) + ε I) q̇ = Σ Aᵀ W b, the frame task's default
    # Levenberg–Marquardt damping λ = μ ℓ ‖W^½ e‖ included
    H = controller.regularization * np.eye(robot.n)
    rhs = np.zeros(robot.n)
    assert track.evaluate(robot, q, DT).damping > 0.0
    for task in (track, posture):
        rows = task.evaluate(robot, q, DT)
        WA = rows.weight[:, None] * rows.A
        H += rows.A.T @ WA + rows.damping * np.eye(robot.n)
        rhs += WA.T @ rows.b
    np.testing.assert_allclose(qd, np.linalg.solve(H, rhs), atol=1e-9)
    # a heavier posture weight moves the answer toward the posture rates
    posture.weight = 100.0
    qd_heavy = controller.step(q, DT)
    toward = (q_ref - q) / DT
    assert np.linalg.norm(qd_heavy - toward) < np.linalg.norm(qd - toward)


def test_three_levels_each_acts_in_what_the_higher_leave_free() -> None:
    robot = qpik.robots.planar_chain(6)
    position = qpik.tasks.PositionTask(gain=10.0)  # x, y (z row is always zero)
    elbow = qpik.tasks.PositionTask("link3", weight=1.0, gain=10.0, priority=1)
    posture = qpik.tasks.PostureTask(np.zeros(6), weight=1.0, priority=2)
    T = robot.fk(robot.q_neutral + 0.3)
    position.set_target(T)
    elbow_target = robot.fk(robot.q_neutral - 0.2, "link3")
    elbow.set_target(elbow_target)
    q = robot.q_neutral + np.array([0.3, 0.2, 0.1, -0.1, 0.2, 0.4])
    controller = qpik.Controller(robot, [position, elbow, posture])
    alone = qpik.Controller(robot, [qpik.tasks.PositionTask(gain=10.0)])
    alone.tasks[0].set_target(T)
    two = qpik.Controller(
        robot,
        [
            qpik.tasks.PositionTask(gain=10.0),
            qpik.tasks.PositionTask("link3", weight=1.0, gain=10.0, priority=1),
        ],
    )
    two.tasks[0].set_target(T)
    two.tasks[1].set_target(elbow_target)
    qd3, qd1, qd2 = controller.step(q, DT), alone.step(q, DT), two.step(q, DT)
    J_tip = robot.jacobian(q)[:2]
    J_elbow = robot.jacobian(q, "link3")[:2]
    np.testing.assert_allclose(J_tip @ qd3, J_tip @ qd1, atol=1e-8)
    np.testing.assert_allclose(J_elbow @ qd3, J_elbow @ qd2, atol=1e-8)
    assert controller.last.levels == 3


@requires_compiler
def test_problem_groups_tasks_by_level_and_is_compiled() -> None:
    robot = qpik.robots.ur5e()
    track = qpik.tasks.FrameTask()
    track.set_target(robot.fk(robot.q_neutral))
    posture = qpik.tasks.PostureTask(robot.q_neutral, priority=3)
    damping = qpik.tasks.DampingTask(priority=3)
    problem = qpik.Controller(robot, [posture, track, damping]).problem
    assert [level.priority for level in problem.levels] == [0, 3]
    assert problem.levels[0].tasks == [track] and problem.levels[1].tasks == [posture, damping]
    assert problem.levels[1].frozen.shape == (6, robot.n)  # the frozen rows of level 0
    assert problem.mode == "compiled"
