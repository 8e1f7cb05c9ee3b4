"""One task object serves several controllers at once, as in pink and mink."""

from __future__ import annotations

import numpy as np

import qpik
from qpik import constraints as qc

DT = 0.01


def test_one_frame_task_shared_by_two_controllers_with_different_backends() -> None:
    robot = qpik.robots.panda()
    track = qpik.tasks.FrameTask(position_weight=1.0, orientation_weight=0.5, gain=20.0)
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-4)
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    first = qpik.Controller(robot, [track, posture], limits, solver="daqp")
    second = qpik.Controller(robot, [track, posture], limits, solver="proxsuite")
    alone = qpik.tasks.FrameTask(position_weight=1.0, orientation_weight=0.5, gain=20.0)
    reference = qpik.Controller(robot, [alone, posture], limits)
    q = robot.q_neutral.copy()
    for k in range(3):
        T = robot.fk(q)
        T[:3, 3] += [0.02 * (k + 1), -0.01, 0.01]
        track.set_target(T)  # one call moves both controllers
        alone.set_target(T)
        expected = reference.step(q, DT)
        np.testing.assert_allclose(first.step(q, DT), expected, atol=1e-9)
        np.testing.assert_allclose(second.step(q, DT), expected, atol=1e-6)
        assert np.linalg.norm(expected) > 1e-2
    first.remove_task(track)  # the other controller keeps it, and keeps following it
    T[:3, 3] += [0.0, 0.03, 0.0]
    track.set_target(T)
    alone.set_target(T)
    np.testing.assert_allclose(second.step(q, DT), reference.step(q, DT), atol=1e-6)
    np.testing.assert_allclose(first.step(q, DT), 0.0, atol=1e-12)  # only the posture, at its target
    track.position_weight = 0.0  # weights are shared parameters too
    alone.position_weight = 0.0
    np.testing.assert_allclose(second.step(q, DT), reference.step(q, DT), atol=1e-5)
