"""Parameters belong to the task or constraint that declares them, with a public API."""

from __future__ import annotations

import numpy as np
import pytest

import qpik


def test_parameters_are_declared_read_and_written_by_name() -> None:
    task = qpik.tasks.PostureTask(np.zeros(3), weight=2.0)
    assert set(task.parameters) == {"weight", "gain", "lm_damping", "target"}
    task.set_parameter("target", [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(task.target, [1.0, 2.0, 3.0])
    with pytest.raises(qpik.InvalidInputError, match="target needs 3 values, got 2"):
        task.set_parameter("target", [1.0, 2.0])
    with pytest.raises(qpik.InvalidInputError, match="NaN or inf"):
        task.set_parameter("target", [1.0, np.nan, 0.0])
    with pytest.raises(qpik.InvalidInputError, match="has no parameter 'goal'; it has weight, gain"):
        task.set_parameter("goal", 1.0)
    with pytest.raises(qpik.InvalidInputError, match="already has a parameter 'target'"):
        task.parameter("target", 0.0)


def test_a_parameter_is_named_as_its_attribute_and_an_old_name_says_the_new() -> None:
    task = qpik.tasks.FrameTask(lm_damping=1e-3)
    avoid = qpik.constraints.CollisionAvoidance(influence_distance=0.2)
    assert task.parameters["lm_damping"][0] == task.lm_damping == 1e-3
    assert avoid.parameters["influence_distance"][0] == avoid.influence_distance == 0.2
    for owner, old, new in ((task, "lm", "lm_damping"), (avoid, "influence", "influence_distance")):
        assert old not in owner.parameters
        with pytest.raises(KeyError, match=f"it is called '{new}'"):
            owner.parameters[old]
        with pytest.raises(qpik.InvalidInputError, match=f"it is called '{new}'"):
            owner.set_parameter(old, 0.1)


def test_the_layout_is_fixed_once_a_problem_uses_it() -> None:
    robot = qpik.robots.ur5e()
    task = qpik.tasks.PostureTask(robot.q_neutral)
    qpik.Controller(robot, [task])
    with pytest.raises(qpik.InvalidInputError, match="declare 'extra' in __init__"):
        task.parameter("extra", 1.0)


def test_weights_gains_and_damping_are_checked() -> None:
    with pytest.raises(qpik.InvalidInputError, match="weight must be >= 0"):
        qpik.tasks.FrameTask().weight = -1.0
    with pytest.raises(qpik.InvalidInputError, match="weight must be >= 0"):
        qpik.tasks.PostureTask(np.zeros(2), weight=[1.0, -1.0])
    with pytest.raises(qpik.InvalidInputError, match="gain must be >= 0"):
        qpik.tasks.PositionTask(gain=-2.0)
    with pytest.raises(qpik.InvalidInputError, match="lm_damping must be >= 0"):
        qpik.tasks.FrameTask(lm_damping=-1e-3)
    task = qpik.tasks.FrameTask(gain=3.0, lm_damping=1e-2)
    assert (task.gain, task.lm_damping) == (3.0, 1e-2)
    task.gain = None
    assert task.gain is None


def test_rate_tasks_have_no_gain_and_pose_tasks_only_their_own_weights() -> None:
    with pytest.raises(AttributeError, match="rate task: it has no error, so no gain"):
        _ = qpik.tasks.DampingTask().gain
    assert qpik.tasks.ManipulabilityTask(gain=2.0).gain == 2.0
    assert qpik.tasks.DriftCorrectionTask(weight=1.0).gain is None
    with pytest.raises(TypeError):
        qpik.tasks.OrientationTask(position_weight=1.0)  # type: ignore[call-arg]
    with pytest.raises(AttributeError):
        _ = qpik.tasks.OrientationTask().position_weight  # type: ignore[attr-defined]
    frame = qpik.tasks.FrameTask(position_weight=2.0, orientation_weight=0.5)
    np.testing.assert_array_equal(frame.weight, [2, 2, 2, 0.5, 0.5, 0.5])
