"""Every public setting of a task or constraint is live (the next step reflects it) or
refuses a write once a controller is built; none is silently ignored."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik import tasks as qt
from qpik.collision import Obstacle, Sphere
from qpik.parameters import ScalarParameter
from qpik.spatial import translation

ROBOT = qpik.robots.panda()


def _items() -> list[qpik.parameters.Parametrized]:
    ball = Obstacle(Sphere(0.05), translation(np.array([0.5, 0.0, 0.5])), name="ball")
    return [
        qt.FrameTask(),
        qt.PositionTask(),
        qt.OrientationTask(),
        qt.PostureTask(ROBOT.q_neutral, weight=1e-3),
        qt.DampingTask(1e-3),
        qt.ManipulabilityTask(),
        qc.JointPositionLimits(),
        qc.JointVelocityLimits(),
        qc.JointAccelerationLimits(10.0),
        qc.CollisionAvoidance([ball]),
        ball,
    ]


def _controller(items: list[qpik.parameters.Parametrized]) -> qpik.Controller:
    tasks = [i for i in items if isinstance(i, qt.Task)]
    for task in tasks:
        if isinstance(task, qt.PoseTask):
            task.set_target(ROBOT.fk(ROBOT.q_neutral))
    constraints = [i for i in items if isinstance(i, qc.Constraint)]
    return qpik.Controller(ROBOT, tasks, constraints)


def test_settings_read_at_build_refuse_a_write_after_it() -> None:
    items = _items()
    before = {id(i): {name: getattr(i, name) for name in type(i).fixed_after_build} for i in items}
    for item in items:  # before a build they may still change
        for name, value in before[id(item)].items():
            setattr(item, name, value)
    _controller(items).step(ROBOT.q_neutral, 0.01)
    checked = 0
    for item in items:
        for name, value in before[id(item)].items():
            with pytest.raises(qpik.InvalidInputError, match=rf"{type(item).__name__}\.{name} is read when"):
                setattr(item, name, value)
            checked += 1
    assert checked >= 12


def test_settings_that_are_parameters_reach_the_next_step() -> None:
    """Each ScalarParameter attribute (weights, gains, damping, distances) writes the
    parameter array the compiled problem reads."""
    items = _items()
    controller = _controller(items)
    controller.step(ROBOT.q_neutral, 0.01)
    checked = 0
    for item in items:
        descriptors = {
            name: value for klass in reversed(type(item).__mro__) for name, value in vars(klass).items()
        }
        for name, descriptor in descriptors.items():
            if not isinstance(descriptor, ScalarParameter) or name not in item.parameters:
                continue
            view = item.parameters[name]  # a ScalarParameter's parameter is named as its attribute
            setattr(item, name, 0.5)
            assert view[0] == 0.5 and np.shares_memory(view, item.bind())
            checked += 1
    assert checked >= 8
    controller.step(ROBOT.q_neutral, 0.01)


def test_a_live_velocity_limit_is_a_new_constraint() -> None:
    """The way to change a limit read at build: a new constraint, a new build."""
    task = qt.FrameTask()
    task.set_target(ROBOT.fk(ROBOT.q_neutral) @ translation(np.array([0.3, 0.0, 0.0])))
    limits = qc.JointVelocityLimits(0.5)
    controller = qpik.Controller(ROBOT, [task], [limits])
    assert np.abs(controller.step(ROBOT.q_neutral, 0.01)).max() == pytest.approx(0.5)
    with pytest.raises(qpik.InvalidInputError, match="v_max is read when"):
        limits.v_max = 0.1
    controller.remove_constraint(limits)
    controller.add_constraint(qc.JointVelocityLimits(0.1))
    assert np.abs(controller.step(ROBOT.q_neutral, 0.01)).max() == pytest.approx(0.1)


def test_a_write_to_an_attribute_nothing_reads_is_refused_after_the_build() -> None:
    """A constructor's argument kept under another name (``on_infeasible`` is stored as
    ``relaxable``) or a misspelt weight: before the build it is the caller's business,
    after it nothing would read it, so the write raises instead of being ignored."""
    robot = qpik.robots.panda()
    avoid = qc.CollisionAvoidance([], self_collision=True)
    track = qt.FrameTask()
    qpik.Controller(robot, [track], [qc.JointPositionLimits(), avoid])
    for owner, name in ((avoid, "on_infeasible"), (track, "postion_weight"), (track, "Weight")):
        with pytest.raises(qpik.InvalidInputError, match=f"no attribute '{name}'"):
            setattr(owner, name, 1.0)
    track.position_weight = 2.0  # a live setting still is
    assert track.position_weight == 2.0


def test_a_controllers_regularization_written_after_the_build_holds_from_the_next_step() -> None:
    """It was read once, when the problem was built: a later write read back but changed
    nothing. Now the next step equals that of a controller built with the new value."""
    robot = qpik.robots.panda()

    def controller(regularization: float) -> qpik.Controller:
        track = qt.FrameTask()
        target = robot.fk(robot.q_neutral)
        target[:3, 3] += [0.3, 0.1, -0.1]
        track.set_target(target)
        return qpik.Controller(robot, [track], [qc.JointVelocityLimits()], regularization=regularization)

    written, built = controller(1e-9), controller(1.0)
    q = robot.q_neutral + 0.1
    before = written.step(q, 0.01)
    written.reset()
    written.regularization = 1.0
    np.testing.assert_allclose(written.step(q, 0.01), built.step(q, 0.01), atol=1e-12)
    assert np.linalg.norm(before - written.step(q, 0.01)) > 1e-3  # the write did change the step
    with pytest.raises(qpik.InvalidInputError, match="regularization"):
        written.regularization = -1.0
