"""Rotations, quaternions and angle sets: group identities, round trips, numpy = CasADi."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from qpik import spatial

vectors = arrays(np.float64, 3, elements=st.floats(-3.0, 3.0))
small = arrays(np.float64, 3, elements=st.floats(-1e-7, 1e-7))


def _rotation(rng: np.random.Generator) -> np.ndarray:
    return spatial.so3_exp(rng.normal(size=3))


@settings(max_examples=200, deadline=None)
@given(vectors)
def test_exp_log_round_trip(omega: np.ndarray) -> None:
    theta = np.linalg.norm(omega)
    if theta > np.pi - 1e-6:  # log returns the shortest rotation; compare matrices there
        R = spatial.so3_exp(omega)
        np.testing.assert_allclose(spatial.so3_exp(spatial.so3_log(R)), R, atol=1e-9)
    else:
        np.testing.assert_allclose(spatial.so3_log(spatial.so3_exp(omega)), omega, atol=1e-9)


@given(small)
def test_exp_log_near_identity(omega: np.ndarray) -> None:
    np.testing.assert_allclose(spatial.so3_log(spatial.so3_exp(omega)), omega, atol=1e-15)
    np.testing.assert_allclose(spatial.so3_exp(omega), np.eye(3) + spatial.skew(omega), atol=1e-13)


def test_log_at_half_turn() -> None:
    for axis in (np.array([1.0, 0, 0]), np.array([0, 1.0, 1.0]) / np.sqrt(2), np.array([0.6, 0, 0.8])):
        w = spatial.so3_log(spatial.so3_exp(np.pi * axis))
        assert np.linalg.norm(w) == pytest.approx(np.pi)
        assert abs(abs(w @ axis) - np.pi) < 1e-9


def test_exp_is_rodrigues_and_rotations_compose() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(-3, 3)
        R = spatial.so3_exp(angle * axis)
        np.testing.assert_allclose(R, spatial.rotation_about(axis, angle), atol=1e-12)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(spatial.rot_z(0.3), spatial.so3_exp([0, 0, 0.3]), atol=1e-15)
    np.testing.assert_allclose(spatial.rot_x(0.3), spatial.so3_exp([0.3, 0, 0]), atol=1e-15)
    np.testing.assert_allclose(spatial.rot_y(0.3), spatial.so3_exp([0, 0.3, 0]), atol=1e-15)


def test_quaternion_matrix_round_trip_and_product() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        A, B = _rotation(rng), _rotation(rng)
        qa, qb = spatial.quat_from_matrix(A), spatial.quat_from_matrix(B)
        assert np.linalg.norm(qa) == pytest.approx(1.0)
        np.testing.assert_allclose(spatial.matrix_from_quat(qa), A, atol=1e-12)
        np.testing.assert_allclose(spatial.matrix_from_quat(spatial.quat_multiply(qa, qb)), A @ B, atol=1e-12)
        np.testing.assert_allclose(
            spatial.quat_multiply(qa, spatial.quat_inverse(qa)), [1, 0, 0, 0], atol=1e-12
        )


def test_quaternion_product_written_out() -> None:
    # i * j = k, j * i = -k with [w, x, y, z]
    i, j = np.array([0.0, 1, 0, 0]), np.array([0.0, 0, 1, 0])
    np.testing.assert_allclose(spatial.quat_multiply(i, j), [0, 0, 0, 1])
    np.testing.assert_allclose(spatial.quat_multiply(j, i), [0, 0, 0, -1])


def test_quaternion_associativity() -> None:
    rng = np.random.default_rng(2)
    a, b, c = (spatial.quat_from_matrix(_rotation(rng)) for _ in range(3))
    left = spatial.quat_multiply(spatial.quat_multiply(a, b), c)
    right = spatial.quat_multiply(a, spatial.quat_multiply(b, c))
    np.testing.assert_allclose(left, right, atol=1e-12)


def test_quaternion_difference_agrees_with_matrix_difference() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        R, R0 = _rotation(rng), _rotation(rng)
        dq = spatial.quat_difference(spatial.quat_from_matrix(R), spatial.quat_from_matrix(R0))
        np.testing.assert_allclose(spatial.matrix_from_quat(dq), R @ R0.T, atol=1e-12)
        # Δq * q0 = q, the defining relation of the notes
        np.testing.assert_allclose(
            spatial.matrix_from_quat(spatial.quat_multiply(dq, spatial.quat_from_matrix(R0))), R, atol=1e-12
        )
        np.testing.assert_allclose(spatial.quat_to_rotvec(dq), spatial.so3_log(R @ R0.T), atol=1e-9)


def test_quaternion_from_matrix_at_half_turns() -> None:
    for R in (np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])):
        np.testing.assert_allclose(spatial.matrix_from_quat(spatial.quat_from_matrix(R)), R, atol=1e-12)


@pytest.mark.parametrize("sequence", ["ZYX", "XYZ", "YZX", "ZXY", "xyz", "zyx", "yxz"])
def test_euler_round_trip(sequence: str) -> None:
    rng = np.random.default_rng(4)
    for _ in range(30):
        angles = rng.uniform([-3, -1.5, -3], [3, 1.5, 3])
        R = spatial.euler_to_matrix(angles, sequence)
        np.testing.assert_allclose(spatial.matrix_to_euler(R, sequence), angles, atol=1e-9)


def test_euler_zyx_is_the_notes_321_set_and_rpy_is_fixed_xyz() -> None:
    a, b, c = 0.3, -0.4, 1.1
    np.testing.assert_allclose(
        spatial.euler_to_matrix([a, b, c], "ZYX"), spatial.rot_z(a) @ spatial.rot_y(b) @ spatial.rot_x(c)
    )
    np.testing.assert_allclose(
        spatial.rpy_to_matrix([a, b, c]), spatial.rot_z(c) @ spatial.rot_y(b) @ spatial.rot_x(a)
    )


def test_euler_gimbal_lock_still_reproduces_the_matrix() -> None:
    R = spatial.euler_to_matrix([0.7, np.pi / 2, -0.2], "ZYX")
    np.testing.assert_allclose(
        spatial.euler_to_matrix(spatial.matrix_to_euler(R, "ZYX"), "ZYX"), R, atol=1e-12
    )


def test_small_quaternion_vector_is_half_the_321_euler_angles() -> None:
    # the notes: for small angles n̂ approximates 1/2 times the 3-2-1 Euler angles
    angles = np.array([1e-4, -2e-4, 3e-4])
    n = spatial.quat_from_matrix(spatial.euler_to_matrix(angles, "ZYX"))[1:]
    np.testing.assert_allclose(n, 0.5 * angles[::-1], rtol=1e-3)  # error is second order


def test_transform_inverse_and_pose_error() -> None:
    rng = np.random.default_rng(5)
    T = spatial.transform(_rotation(rng), rng.normal(size=3))
    np.testing.assert_allclose(spatial.transform_inverse(T) @ T, np.eye(4), atol=1e-12)
    Td = spatial.transform(_rotation(rng), rng.normal(size=3))
    e = spatial.pose_error(T, Td)
    np.testing.assert_allclose(e[:3], Td[:3, 3] - T[:3, 3])
    np.testing.assert_allclose(spatial.so3_exp(e[3:]) @ T[:3, :3], Td[:3, :3], atol=1e-12)
    assert np.allclose(spatial.pose_error(T, T), 0.0)
    small = spatial.transform(spatial.so3_exp([1e-4, 2e-4, -1e-4])) @ T
    np.testing.assert_allclose(
        spatial.pose_error(T, small, "quaternion"), spatial.pose_error(T, small), atol=1e-10
    )


def _numpy_and_casadi(function, *args):
    symbols = [
        ca.SX.sym(f"x{i}", *np.shape(a)) if np.ndim(a) else ca.SX.sym(f"x{i}") for i, a in enumerate(args)
    ]
    f = ca.Function("f", symbols, [function(*symbols)])
    return np.asarray(function(*args), dtype=float), np.array(f(*args), dtype=float)


def test_numpy_and_casadi_give_the_same_numbers() -> None:
    rng = np.random.default_rng(6)
    R, R0 = _rotation(rng), _rotation(rng)
    w = rng.normal(size=3)
    quat = spatial.quat_from_matrix(R)
    cases = [
        (spatial.so3_exp, w),
        (spatial.so3_exp, np.array([1e-9, 0, 0])),
        (spatial.so3_log, R),
        (spatial.so3_log, np.eye(3)),
        (spatial.so3_log, spatial.so3_exp(np.array([0, np.pi, 0]))),
        (spatial.quat_from_matrix, R),
        (spatial.quat_from_matrix, np.diag([-1.0, 1, -1])),
        (spatial.matrix_from_quat, quat),
        (spatial.quat_to_rotvec, quat),
        (spatial.rotvec_to_quat, w),
        (spatial.skew, w),
        (spatial.vee, R),
        (lambda a: spatial.matrix_to_euler(a, "ZYX"), R),
        (lambda a: spatial.euler_to_matrix(a, "xyz"), w),
        (lambda a, b: spatial.quat_difference(a, b), quat, spatial.quat_from_matrix(R0)),
        (lambda a, b: spatial.orientation_error(a, b), R, R0),
        (lambda a, b: spatial.orientation_error(a, b, "quaternion"), R, R0),
        (lambda a, b: spatial.pose_error(a, b), spatial.transform(R, w), spatial.transform(R0)),
        (spatial.transform_inverse, spatial.transform(R, w)),
        (spatial.rot_x, 0.4),
        (spatial.rot_y, 0.4),
        (spatial.rot_z, 0.4),
    ]
    for function, *args in cases:
        expected, symbolic = _numpy_and_casadi(function, *args)
        np.testing.assert_allclose(
            symbolic.reshape(expected.shape),
            expected,
            atol=1e-12,
            err_msg=getattr(function, "__name__", "lambda"),
        )


def test_bad_sequences_and_kinds_raise() -> None:
    from qpik import InvalidInputError

    for bad in ("ZZX", "XyZ", "XY", "abc"):
        with pytest.raises(InvalidInputError, match="sequence"):
            spatial.euler_to_matrix([0, 0, 0], bad)
    with pytest.raises(InvalidInputError, match="orientation error kind"):
        spatial.orientation_error(np.eye(3), np.eye(3), "euler")  # type: ignore[arg-type]
