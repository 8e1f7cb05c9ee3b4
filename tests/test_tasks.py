"""Every task's rows: Jacobians against finite differences, zero at target, convergence."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik import spatial

ROBOTS = ["ur5e", "panda", "iiwa14", "puma560"]


def _target_near(robot: qpik.Robot, q: np.ndarray, rng: np.random.Generator, angle: float = 0.8):
    T = robot.fk(q)
    T[:3, :3] = spatial.so3_exp(rng.normal(size=3) * angle / np.sqrt(3)) @ T[:3, :3]
    T[:3, 3] += rng.normal(size=3) * 0.1
    return T


def _error_tasks(robot: qpik.Robot, rng: np.random.Generator) -> list[qpik.tasks.Task]:
    q0 = robot.q_neutral
    T = _target_near(robot, q0, rng)
    frame = qpik.tasks.FrameTask(position_weight=2.0, orientation_weight=0.5)
    quat = qpik.tasks.FrameTask(orientation="quaternion")
    position = qpik.tasks.PositionTask("link4")
    orientation = qpik.tasks.OrientationTask("link5")
    for task in (frame, quat, position, orientation):
        task.set_target(T)
    drift = qpik.tasks.DriftCorrectionTask(weight=3.0)
    drift.set_reference(q0 + 0.3)
    return [frame, quat, position, orientation, qpik.tasks.PostureTask(q0 + 0.2, weight=1.0), drift]


@pytest.mark.parametrize("name", ROBOTS)
def test_task_matrix_is_minus_the_error_derivative(name: str) -> None:
    robot = qpik.robots.BUILTIN[name]()
    rng = np.random.default_rng(0)
    for task in _error_tasks(robot, rng):
        for _ in range(3):
            q = robot.q_neutral + rng.normal(size=robot.n) * 0.3
            np.testing.assert_allclose(
                task.evaluate(robot, q).A,
                minus_error_derivative(robot, task, q),
                atol=1e-6,
                err_msg=repr(task),
            )


def test_orientation_rows_are_exact_even_near_a_half_turn() -> None:
    robot = qpik.robots.ur5e()
    q = robot.q_neutral
    T = robot.fk(q)
    T[:3, :3] = spatial.rot_z(3.1) @ T[:3, :3]
    task = qpik.tasks.OrientationTask()
    task.set_target(T)
    assert np.linalg.norm(task.evaluate(robot, q).error) == pytest.approx(3.1)
    np.testing.assert_allclose(task.evaluate(robot, q).A, minus_error_derivative(robot, task, q), atol=1e-6)


def test_frame_task_rows_follow_the_notes_near_the_target() -> None:
    # at the target: A = J, b = feed-forward twist (the notes' q̇ = J†(ẋ + γΔx) with Δx = 0)
    robot = qpik.robots.panda()
    q = robot.q_neutral
    task = qpik.tasks.FrameTask(gain=5.0)
    twist = np.array([0.1, -0.2, 0.05, 0.3, 0.1, -0.4])
    task.set_target(robot.fk(q), twist)
    rows = task.evaluate(robot, q)
    np.testing.assert_allclose(rows.A, robot.jacobian(q), atol=1e-12)
    np.testing.assert_allclose(rows.b, twist, atol=1e-12)
    np.testing.assert_allclose(rows.error, 0.0, atol=1e-12)


def test_gain_none_means_one_over_dt() -> None:
    robot = qpik.robots.ur5e()
    q = robot.q_neutral
    task = qpik.tasks.PositionTask()
    T = robot.fk(q)
    T[:3, 3] += [0.01, 0.0, 0.0]
    task.set_target(T)
    np.testing.assert_allclose(task.evaluate(robot, q, dt=0.02).b, [0.5, 0.0, 0.0], atol=1e-12)
    task.gain = 2.0
    np.testing.assert_allclose(task.evaluate(robot, q, dt=0.02).b, [0.02, 0.0, 0.0], atol=1e-12)


def test_lm_damping_is_proportional_to_the_weighted_error() -> None:
    robot = qpik.robots.ur5e()
    q = robot.q_neutral
    task = qpik.tasks.FrameTask(position_weight=2.0, orientation_weight=0.0, lm_damping=0.5)
    T = robot.fk(q)
    T[:3, 3] += [0.3, 0.0, 0.4]
    task.set_target(T)
    # λ = μ ℓ ‖W^½ e‖: ‖e‖ = 0.5 m on rows of weight 2
    expected = 0.5 * qpik.tasks.base.LM_LEVER * np.sqrt(2.0 * 0.25)
    assert task.evaluate(robot, q).damping == pytest.approx(expected)


def test_manipulability_gradient_matches_finite_differences() -> None:
    for robot in (qpik.robots.ur5e(), qpik.robots.iiwa14()):
        task = qpik.tasks.ManipulabilityTask(gain=1.0)
        rng = np.random.default_rng(1)
        for _ in range(3):
            q = robot.q_neutral + rng.normal(size=robot.n) * 0.3
            grad = task.evaluate(robot, q).b
            h = 1e-6
            fd = np.zeros(robot.n)
            for i in range(robot.n):
                step = np.zeros(robot.n)
                step[i] = h
                fd[i] = (
                    qpik.manipulability(robot.jacobian(q + step))
                    - qpik.manipulability(robot.jacobian(q - step))
                ) / (2 * h)
            np.testing.assert_allclose(grad, fd, atol=1e-7)


def minus_error_derivative(
    robot: qpik.Robot, task: qpik.tasks.Task, q: np.ndarray, h: float = 1e-6
) -> np.ndarray:
    """Central differences of ``-error(q)``, column by column, through the public ``evaluate``."""
    columns = []
    for i in range(q.size):
        step = np.zeros(q.size)
        step[i] = h
        columns.append(
            -(task.evaluate(robot, q + step).error - task.evaluate(robot, q - step).error) / (2 * h)
        )
    return np.column_stack(columns)


def _controller(robot: qpik.Robot, *tasks: qpik.tasks.Task) -> qpik.Controller:
    return qpik.Controller(
        robot, list(tasks), [qpik.constraints.JointPositionLimits(), qpik.constraints.JointVelocityLimits()]
    )


@pytest.mark.parametrize("name", ROBOTS)
def test_tasks_at_their_target_give_zero_rates(name: str) -> None:
    robot = qpik.robots.BUILTIN[name]()
    q = robot.q_neutral
    frame = qpik.tasks.FrameTask()
    frame.set_target(robot.fk(q))
    for tasks in (
        [frame],
        [frame, qpik.tasks.PostureTask(q, priority=1)],
        [qpik.tasks.PostureTask(q, weight=1.0)],
        [frame, qpik.tasks.DampingTask()],
    ):
        qd = _controller(robot, *tasks).step(q, 0.01)
        np.testing.assert_allclose(qd, 0.0, atol=1e-12)


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("orientation", ["rotation_vector", "quaternion"])
def test_reachable_static_target_converges_in_50_steps(name: str, orientation: str) -> None:
    robot = qpik.robots.BUILTIN[name]()
    rng = np.random.default_rng(2)
    q_goal = robot.q_neutral + rng.uniform(-0.15, 0.15, robot.n)
    task = qpik.tasks.FrameTask(gain=None, orientation=orientation)
    task.set_target(robot.fk(q_goal))
    controller = _controller(robot, task)
    q = robot.q_neutral.copy()
    for _ in range(50):
        q = robot.integrate(q, controller.step(q, 0.01), 0.01)
    error = spatial.pose_error(robot.fk(q), robot.fk(q_goal))
    assert np.linalg.norm(error) < 1e-6


def test_manipulability_task_raises_the_index_in_the_null_space() -> None:
    robot = qpik.robots.iiwa14()
    q = robot.q_neutral + np.array([0.3, 0.0, 0.4, 0.0, -0.2, 0.0, 0.0])  # off the symmetric pose
    track = qpik.tasks.FrameTask()
    track.set_target(robot.fk(q))
    controller = _controller(robot, track, qpik.tasks.ManipulabilityTask(weight=1.0, gain=100.0, priority=1))
    start = qpik.manipulability(robot.jacobian(q))
    for _ in range(200):
        q = robot.integrate(q, controller.step(q, 0.01), 0.01)
    assert qpik.manipulability(robot.jacobian(q)) > start * 1.01
    assert np.linalg.norm(spatial.pose_error(robot.fk(q), track.target)) < 1e-6


def test_reprs_say_what_they_are() -> None:
    robot = qpik.robots.ur5e()
    task = qpik.tasks.FrameTask("link3", position_weight=2.0, priority=0)
    assert repr(task) == "FrameTask('link3', position_weight=2, orientation_weight=1, gain=None, priority=0)"
    assert "PostureTask(weight=0.001" in repr(qpik.tasks.PostureTask(robot.q_neutral))
    assert repr(qpik.constraints.JointPositionLimits(0.1)) == "JointPositionLimits(margin=0.1)"
    task.set_target(robot.fk(robot.q_neutral))
    assert "FrameTask('link3'" in repr(_controller(robot, task))
