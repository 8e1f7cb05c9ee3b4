"""Bad input to the controller and its tasks raises the documented errors; never a NaN q̇."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import qpik
from qpik import constraints as qc


@pytest.fixture
def setup() -> tuple[qpik.Robot, qpik.Controller, qpik.tasks.FrameTask]:
    robot = qpik.robots.ur5e()
    task = _holding_task(robot)
    return robot, qpik.Controller(robot, [task], [qc.JointPositionLimits()]), task


@pytest.mark.parametrize("q", [np.full(6, np.nan), np.r_[np.inf, np.zeros(5)], np.zeros(5), [0, 0], "x"])
def test_bad_q(setup, q) -> None:
    _, controller, _ = setup
    with pytest.raises(qpik.InvalidInputError, match="q"):
        controller.step(q, 0.01)


@pytest.mark.parametrize("dt", [0.0, -0.01, np.nan, np.inf, "fast", None])
def test_bad_dt(setup, dt) -> None:
    robot, controller, _ = setup
    with pytest.raises(qpik.InvalidInputError, match="dt"):
        controller.step(robot.q_neutral, dt)


def test_target_must_be_a_rigid_transform(setup) -> None:
    robot, _, task = setup
    T = robot.fk(robot.q_neutral)
    scaled, last_row = T.copy(), T.copy()
    scaled[:3, :3] *= 2.0
    last_row[3, 3] = 1.5
    for bad, message in [
        (scaled, "rotation"),
        (np.eye(3), "shape"),
        (np.full((4, 4), np.nan), "NaN"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "rotation"),
        (last_row, "last row"),
    ]:
        with pytest.raises(qpik.InvalidInputError, match=message):
            task.set_target(bad)
    with pytest.raises(qpik.InvalidInputError, match="twist"):
        task.set_target(T, twist=np.zeros(5))
    with pytest.raises(qpik.InvalidInputError, match="twist"):
        task.set_target(T, twist=np.full(6, np.nan))


def test_unknown_frame_is_named_when_the_controller_is_built() -> None:
    robot = qpik.robots.ur5e()
    with pytest.raises(qpik.FrameNotFoundError, match=r"'tool0'.*link3"):
        qpik.Controller(robot, [qpik.tasks.FrameTask("tool0")])


@pytest.mark.parametrize(
    "make",
    [
        lambda: qpik.tasks.FrameTask(position_weight=-1.0),
        lambda: qpik.tasks.FrameTask(orientation_weight=np.nan),
        lambda: qpik.tasks.FrameTask(gain=-2.0),
        lambda: qpik.tasks.FrameTask(lm_damping=-1.0),
        lambda: qpik.tasks.FrameTask(orientation="euler"),
        lambda: qpik.tasks.FrameTask(priority=-1),
        lambda: qpik.tasks.FrameTask(priority=1.5),
        lambda: qpik.tasks.PostureTask(np.zeros(6), weight=-1e-3),
        lambda: qpik.tasks.PostureTask(np.zeros(6), weight=np.ones(5)),
        lambda: qpik.tasks.PostureTask(np.full(6, np.nan)),
        lambda: qpik.tasks.DampingTask(weight=-1.0),
        lambda: qpik.tasks.DriftCorrectionTask(weight=-1.0),
        lambda: qpik.tasks.ManipulabilityTask(gain=0.0),
        lambda: qc.JointPositionLimits(margin=-0.1),
        lambda: qc.JointVelocityLimits(v_max=0.0),
        lambda: qc.JointVelocityLimits(v_max=np.nan),
        lambda: qc.JointAccelerationLimits(a_max=-1.0),
    ],
)
def test_bad_parameters_raise_invalid_input(make) -> None:
    with pytest.raises(qpik.InvalidInputError):
        make()


def test_weight_setters_check_their_value(setup) -> None:
    _, _, task = setup
    with pytest.raises(qpik.InvalidInputError, match="position_weight"):
        task.position_weight = -1.0
    with pytest.raises(qpik.InvalidInputError, match="gain"):
        task.gain = float("nan")


def test_step_before_a_target_is_set_names_the_task() -> None:
    robot = qpik.robots.ur5e()
    controller = qpik.Controller(robot, [qpik.tasks.FrameTask("link5")])
    with pytest.raises(qpik.InvalidInputError, match=r"FrameTask\('link5'.*no target"):
        controller.step(robot.q_neutral, 0.01)


def test_drift_task_needs_a_reference_of_the_right_size() -> None:
    robot = qpik.robots.ur5e()
    drift = qpik.tasks.DriftCorrectionTask(weight=1.0)
    with pytest.raises(qpik.InvalidInputError, match="set_reference"):
        qpik.Controller(robot, [drift])
    drift.set_reference(np.zeros(5))
    with pytest.raises(qpik.InvalidInputError, match="6 joints"):
        qpik.Controller(robot, [drift])


def test_posture_of_the_wrong_size_is_rejected_at_build() -> None:
    with pytest.raises(qpik.InvalidInputError, match=r"PostureTask has 5 joints"):
        qpik.Controller(qpik.robots.ur5e(), [qpik.tasks.PostureTask(np.zeros(5))])


def test_bad_composition() -> None:
    robot = qpik.robots.ur5e()
    with pytest.raises(qpik.InvalidInputError, match="at least one task"):
        qpik.Controller(robot, [])
    with pytest.raises(qpik.InvalidInputError, match="tasks must be qpik tasks"):
        qpik.Controller(robot, ["track"])  # type: ignore[list-item]
    with pytest.raises(qpik.InvalidInputError, match="on_infeasible"):
        qpik.Controller(robot, [qpik.tasks.DampingTask()], on_infeasible="ignore")  # type: ignore[arg-type]


def test_adding_and_removing_tasks_rebuilds_but_targets_do_not() -> None:
    robot = qpik.robots.ur5e()
    task = _holding_task(robot)
    controller = qpik.Controller(robot, [task])
    problem = controller.problem
    task.set_target(robot.fk(robot.q_neutral + 0.1))
    assert controller.problem is problem
    posture = qpik.tasks.PostureTask(robot.q_neutral, priority=1)
    controller.add_task(posture)
    assert controller.problem is not problem and controller.last.levels == 0
    np.testing.assert_allclose(task.target, robot.fk(robot.q_neutral + 0.1))  # kept across the rebuild
    controller.step(robot.q_neutral, 0.01)
    assert controller.last.levels == 2
    controller.remove_task(posture)
    controller.step(robot.q_neutral, 0.01)
    assert controller.last.levels == 1


def test_never_nan_even_at_a_singularity() -> None:
    robot = qpik.robots.ur5e()
    q = np.zeros(6)  # elbow straight: a boundary singularity
    task = qpik.tasks.FrameTask()
    T = robot.fk(q)
    T[0, 3] -= 0.5  # further out along the singular direction: unreachable
    task.set_target(T)
    controller = qpik.Controller(robot, [task], [qc.JointPositionLimits(), qc.JointVelocityLimits()])
    for _ in range(50):
        qd = controller.step(q, 0.01)
        assert np.all(np.isfinite(qd))
        q = robot.integrate(q, qd, 0.01)


def _holding_task(robot: qpik.Robot) -> qpik.tasks.FrameTask:
    """A frame task whose target is the tip at the neutral pose."""
    task = qpik.tasks.FrameTask()
    task.set_target(robot.fk(robot.q_neutral))
    return task


def test_a_failed_add_keeps_the_working_controller() -> None:
    robot = qpik.robots.ur5e()
    controller = qpik.Controller(robot, [_holding_task(robot)])
    problem = controller.problem
    with pytest.raises(qpik.FrameNotFoundError):
        controller.add_task(qpik.tasks.FrameTask("wrist"))
    assert controller.problem is problem and len(controller.tasks) == 1
    np.testing.assert_allclose(controller.step(robot.q_neutral, 0.01), 0.0, atol=1e-12)
    with pytest.raises(qpik.InvalidInputError, match="not part of this controller"):
        controller.remove_task(qpik.tasks.DampingTask())


def test_limits_of_the_wrong_kind_or_length_are_named() -> None:
    with pytest.raises(qpik.InvalidInputError, match="v_max must be numeric"):
        qc.JointVelocityLimits(v_max="fast")
    robot = qpik.robots.ur5e()
    with pytest.raises(qpik.InvalidInputError, match="a_max must be a scalar or have 6 values"):
        qpik.Controller(robot, [qpik.tasks.DampingTask()], [qc.JointAccelerationLimits(np.ones(5))])
    controller = qpik.Controller(
        robot,
        [qpik.tasks.PostureTask(robot.q_neutral + 1.0, weight=1.0)],
        [qc.JointVelocityLimits(np.linspace(0.1, 0.6, 6))],
    )
    np.testing.assert_allclose(controller.step(robot.q_neutral, 0.01), np.linspace(0.1, 0.6, 6))


@pytest.mark.parametrize(
    "bad",
    [
        lambda q: q + 0j,  # a cast would drop the imaginary part
        lambda q: np.ones(q.size, bool),
        lambda q: [str(x) for x in q],
        lambda q: np.ma.masked_array(q, mask=np.eye(1, q.size, dtype=bool)[0]),  # a cast drops the mask
    ],
)
def test_a_q_that_is_not_real_numbers_is_a_named_error(bad: Any) -> None:
    robot = qpik.robots.ur5e()
    track = qpik.tasks.FrameTask()
    track.set_target(robot.fk(robot.q_neutral))
    controller = qpik.Controller(robot, [track])
    with pytest.raises(qpik.InvalidInputError, match="q "):
        controller.step(bad(robot.q_neutral), 0.01)
    for dt in ("0.01", True):
        with pytest.raises(qpik.InvalidInputError, match="dt must be a number"):
            controller.step(robot.q_neutral, dt)
