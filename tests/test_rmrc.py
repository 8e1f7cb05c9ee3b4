"""qpik.rmrc.follow: the notes' comparison of the resolved-rate laws along a circle."""

from __future__ import annotations

import numpy as np
import pytest

import qpik

DT = 0.01


def _circle(robot: qpik.Robot, radius: float = 0.1, period: float = 5.0):  # type: ignore[no-untyped-def]
    T0 = robot.fk(robot.q_neutral)
    w = 2 * np.pi / period

    def path(t: float) -> tuple[np.ndarray, np.ndarray]:
        T = T0.copy()
        T[:3, 3] += radius * np.array([np.cos(w * t) - 1, np.sin(w * t), 0.0])
        return T, np.r_[radius * w * np.array([-np.sin(w * t), np.cos(w * t), 0.0]), np.zeros(3)]

    return path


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
