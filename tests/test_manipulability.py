"""The notes' analytic results on singularities and pseudo-inverses (§4)."""

from __future__ import annotations

import numpy as np
import pytest

import qpik


def _xy_jacobian(robot: qpik.Robot, q: np.ndarray) -> np.ndarray:
    return robot.jacobian(q)[:2]


def test_planar_2link_determinant_is_l1_l2_sin_theta2() -> None:
    l1, l2 = 0.7, 0.4
    robot = qpik.robots.planar_2link(l1, l2)
    for t1 in np.linspace(-3, 3, 7):
        for t2 in np.linspace(-3, 3, 13):
            J = _xy_jacobian(robot, np.array([t1, t2]))
            assert np.linalg.det(J) == pytest.approx(l1 * l2 * np.sin(t2), abs=1e-12)
            assert qpik.manipulability(J) == pytest.approx(abs(l1 * l2 * np.sin(t2)), abs=1e-12)


def test_planar_2link_is_singular_exactly_at_0_and_pi() -> None:
    robot = qpik.robots.planar_2link()
    grid = np.linspace(-np.pi, np.pi, 721)
    sigma = np.array(
        [qpik.manipulability(_xy_jacobian(robot, np.array([0.3, t])), "min_singular_value") for t in grid]
    )
    singular = grid[sigma < 1e-9]
    assert np.allclose(np.sort(np.abs(singular)), [0.0, np.pi, np.pi])
    J = _xy_jacobian(robot, np.array([0.3, 0.0]))
    assert qpik.manipulability(J, "condition") > 1e12
    assert qpik.manipulability(J, "inverse_condition") < 1e-12
    assert qpik.manipulability(np.zeros((2, 2)), "condition") == np.inf


def test_singular_directions_at_the_2link_singularity_is_radial() -> None:
    robot = qpik.robots.planar_2link()
    for t1 in (0.0, 0.5, -2.0):
        q = np.array([t1, 0.0])
        directions = qpik.singular_directions(_xy_jacobian(robot, q))
        assert directions.shape == (2, 1)
        radial = robot.fk(q)[:2, 3] / np.linalg.norm(robot.fk(q)[:2, 3])
        assert abs(directions[:, 0] @ radial) == pytest.approx(1.0)
    assert qpik.singular_directions(_xy_jacobian(robot, np.array([0.0, 1.0]))).shape == (2, 0)


def test_puma_wrist_rotational_jacobian_determinant_is_sin_theta5() -> None:
    robot = qpik.robots.puma560()
    rng = np.random.default_rng(0)
    for _ in range(30):
        q = rng.uniform(robot.q_min, robot.q_max)
        J_rot = robot.jacobian(q)[3:, 3:]
        assert abs(np.linalg.det(J_rot)) == pytest.approx(abs(np.sin(q[4])), abs=1e-12)


def test_puma_wrist_singularity_aligns_joints_4_and_6() -> None:
    robot = qpik.robots.puma560()
    q = np.array([0.2, 0.5, -1.0, 0.7, 0.0, -0.4])
    J_rot = robot.jacobian(q)[3:, 3:]
    assert np.linalg.det(J_rot) == pytest.approx(0.0, abs=1e-14)
    z4, z6 = J_rot[:, 0], J_rot[:, 2]
    assert abs(z4 @ z6) == pytest.approx(1.0)
    assert qpik.nullspace(J_rot).shape == (3, 1)


def test_moore_penrose_gives_the_minimum_norm_solution() -> None:
    robot = qpik.robots.iiwa14()
    q = robot.q_neutral
    J = robot.jacobian(q)
    xdot = np.array([0.1, -0.2, 0.05, 0.3, 0.0, -0.1])
    qd = qpik.pinv(J, "moore-penrose") @ xdot
    np.testing.assert_allclose(J @ qd, xdot, atol=1e-12)
    N = qpik.nullspace(J)
    assert N.shape == (7, 1)
    np.testing.assert_allclose(J @ N, 0.0, atol=1e-12)
    # adding any self-motion only makes the rates larger
    for scale in (-1.0, -0.1, 0.1, 1.0):
        assert np.linalg.norm(qd + scale * N[:, 0]) > np.linalg.norm(qd)
    np.testing.assert_allclose(qd, np.linalg.lstsq(J, xdot, rcond=None)[0], atol=1e-12)


def test_damped_and_svd_stay_bounded_where_the_inverse_blows_up() -> None:
    robot = qpik.robots.planar_2link()
    xdot = np.array([1.0, 0.0])  # along the arm at θ1 = 0: the radial, singular direction
    for t2 in (1e-3, 1e-6, 1e-9):
        J = _xy_jacobian(robot, np.array([0.0, t2]))
        plain = np.linalg.solve(J, xdot)
        assert np.linalg.norm(plain) > 0.5 / t2  # ~ 1/(l1 s2)
        damping = 1e-4
        assert np.linalg.norm(qpik.pinv(J, "damped", damping=damping) @ xdot) <= 1 / (2 * np.sqrt(damping))
        assert np.linalg.norm(qpik.pinv(J, "svd", rcond=1e-2) @ xdot) < 10.0
    J = _xy_jacobian(robot, np.array([0.0, 0.0]))
    with pytest.raises(qpik.InvalidInputError, match="singular"):
        qpik.pinv(J, "moore-penrose")
    assert np.all(np.isfinite(qpik.pinv(J, "damped")))
    assert np.all(np.isfinite(qpik.pinv(J, "svd")))


def test_pseudo_inverses_agree_with_numpy_away_from_singularities() -> None:
    rng = np.random.default_rng(1)
    for shape in ((3, 5), (6, 6), (6, 4)):
        J = rng.normal(size=shape)
        expected = np.linalg.pinv(J)
        np.testing.assert_allclose(qpik.pinv(J, "moore-penrose"), expected, atol=1e-10)
        np.testing.assert_allclose(qpik.pinv(J, "svd"), expected, atol=1e-10)
        np.testing.assert_allclose(qpik.pinv(J, "damped", damping=1e-12), expected, atol=1e-6)


def test_yoshikawa_is_sqrt_det_j_jt() -> None:
    rng = np.random.default_rng(2)
    J = rng.normal(size=(6, 7))
    assert qpik.manipulability(J) == pytest.approx(np.sqrt(np.linalg.det(J @ J.T)))
    assert qpik.manipulability(rng.normal(size=(6, 3))) == 0.0


def test_bad_arguments_raise() -> None:
    with pytest.raises(qpik.InvalidInputError, match="kind"):
        qpik.manipulability(np.eye(2), kind="volume")  # type: ignore[arg-type]
    with pytest.raises(qpik.InvalidInputError, match="method"):
        qpik.pinv(np.eye(2), method="inverse")  # type: ignore[arg-type]
    with pytest.raises(qpik.InvalidInputError, match="NaN"):
        qpik.pinv(np.array([[np.nan, 1.0]]))
    with pytest.raises(qpik.InvalidInputError, match="2-D"):
        qpik.manipulability(np.ones(3))
    with pytest.raises(qpik.InvalidInputError, match="damping"):
        qpik.pinv(np.eye(2), "damped", damping=-1.0)
