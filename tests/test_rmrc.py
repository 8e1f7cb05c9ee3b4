"""qpik.rmrc.follow: the notes' comparison of the resolved-rate laws along a circle."""

from __future__ import annotations

import numpy as np
import pytest

import qpik

DT = 0.01


def _circle(robot: qpik.Robot, radius: float = 0.1, period: float = 5.0):  # type: ignore[no-untyped-def]
    return qpik.rmrc.circle(robot.fk(robot.q_neutral), radius, period)


def test_the_circle_path_is_a_circle_with_its_own_twist() -> None:
    path = qpik.rmrc.circle(qpik.spatial.translation([0.5, 0.0, 0.3]), 0.1, 4.0)
    for t in np.linspace(0.0, 4.0, 9):
        pose, twist = path(t)
        np.testing.assert_allclose(np.linalg.norm(pose[:3, 3] - [0.4, 0.0, 0.3]), 0.1, atol=1e-15)
        ahead, behind = path(t + 1e-6)[0][:3, 3], path(t - 1e-6)[0][:3, 3]
        np.testing.assert_allclose(twist[:3], (ahead - behind) / 2e-6, atol=1e-8)  # central difference
    np.testing.assert_allclose(path(4.0)[0], path(0.0)[0], atol=1e-15)


def test_euler_drifts_and_the_corrected_laws_do_not() -> None:
    robot = qpik.robots.ur5e()
    runs = {m: qpik.rmrc.follow(robot, _circle(robot), DT, m, steps=1000) for m in qpik.rmrc.METHODS}
    euler = runs["euler"].position_error
    assert euler[-1] > euler[200] > euler[20] > 1e-5  # the error of every step adds up
    for method in ("iterated", "error_correction", "qp"):
        assert runs[method].position_error.max() < 1e-4, method
        assert runs[method].orientation_error.max() < 1e-4, method
    trajectory = runs["euler"]
    assert trajectory.q.shape == (1001, 6) and trajectory.qd.shape == (1000, 6) and trajectory.t[-1] == 10.0


def test_only_the_qp_keeps_the_limits() -> None:
    ur5e = qpik.robots.ur5e()
    lower = ur5e.q_min.copy()
    lower[0] = ur5e.q_neutral[0] - 0.1  # the circle needs more base rotation than this
    robot = ur5e.with_limits(q_min=lower)
    path = _circle(robot)
    for method in ("euler", "iterated", "error_correction"):
        assert qpik.rmrc.follow(robot, path, DT, method, steps=500).q[:, 0].min() < robot.q_min[0] - 1e-3
    qp = qpik.rmrc.follow(robot, path, DT, "qp", steps=500)
    assert qp.q[:, 0].min() >= robot.q_min[0] - 1e-9
    assert np.all(np.abs(qp.qd) <= robot.v_max + 1e-9)


def test_a_path_of_poses_and_bad_input() -> None:
    robot = qpik.robots.panda()
    path = _circle(robot)
    poses = np.array([path(k * DT)[0] for k in range(301)])
    run = qpik.rmrc.follow(robot, poses, DT, "error_correction")
    assert run.q.shape == (301, 7) and run.position_error.max() < 1e-3
    with pytest.raises(qpik.InvalidInputError, match="method"):
        qpik.rmrc.follow(robot, poses, DT, "jacobian_transpose")
    with pytest.raises(qpik.InvalidInputError, match="steps"):
        qpik.rmrc.follow(robot, lambda t: path(t)[0], DT)
    with pytest.raises(qpik.InvalidInputError, match="path"):
        qpik.rmrc.follow(robot, np.zeros((3, 3)), DT)
