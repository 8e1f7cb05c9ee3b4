r"""Rotations, rigid transforms, quaternions and angle sets.

Every function accepts numpy arrays or CasADi symbols (``SX``/``MX``/``DM``) and
returns the same kind: numpy in, numpy out; CasADi in, CasADi out. The
kinematics and the QP builder use the CasADi path, users the numpy path, and the
tests check that both give the same numbers.

Conventions: a rotation vector :math:`\omega = \theta\hat n` has
:math:`R = \exp([\omega]_\times)`; quaternions are ``[w, x, y, z]`` =
:math:`[\psi; \hat n]` (scalar first, as the lecture notes write them);
transforms are 4×4 homogeneous matrices.
"""

from __future__ import annotations

import functools
from typing import Any, Literal

import casadi as ca
import numpy as np

from qpik.compiled import CompiledFunction, dense_function
from qpik.exceptions import InvalidInputError

_SMALL = 1e-10  # below this θ² the closed forms switch to their Taylor series
_CASADI = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*values: Any) -> bool:
    """True when any value is a CasADi matrix (then results are CasADi too).

    Args:
        *values: numbers, numpy arrays or CasADi matrices.

    Returns:
        bool: whether any is a CasADi matrix.
    """
    return any(isinstance(v, _CASADI) for v in values)


def _matrix(rows: list[list[Any]], symbolic: bool) -> Any:
    if symbolic:
        return ca.vertcat(*[ca.horzcat(*row) for row in rows])
    return np.array(rows, dtype=float)


def _vector(items: list[Any], symbolic: bool) -> Any:
    return ca.vertcat(*items) if symbolic else np.array(items, dtype=float)


def _trig(angle: Any) -> tuple[Any, Any]:
    if is_symbolic(angle):
        return ca.cos(angle), ca.sin(angle)
    return np.cos(angle), np.sin(angle)


def _entries(v: Any, count: int) -> list[Any]:
    return [v[i] for i in range(count)]


def skew(v: Any) -> Any:
    r"""The cross-product matrix :math:`[v]_\times` with :math:`[v]_\times u = v \times u`.

    Args:
        v: a 3-vector (numpy or CasADi).

    Returns:
        the 3×3 skew-symmetric matrix, of the same kind as ``v``.
    """
    x, y, z = _entries(v, 3)
    return _matrix([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]], is_symbolic(v))


def vee(S: Any) -> Any:
    r"""Inverse of :func:`skew` on the skew-symmetric part: :math:`\tfrac12(S - S^T)^\vee`.

    Args:
        S: a 3×3 matrix (numpy or CasADi).

    Returns:
        the 3-vector, of the same kind as ``S``.
    """
    items = [0.5 * (S[2, 1] - S[1, 2]), 0.5 * (S[0, 2] - S[2, 0]), 0.5 * (S[1, 0] - S[0, 1])]
    return _vector(items, is_symbolic(S))


def rot_x(angle: Any) -> Any:
    """Rotation by ``angle`` (rad) about x.

    Args:
        angle: rad (a number or a CasADi scalar).

    Returns:
        the 3×3 rotation matrix.
    """
    c, s = _trig(angle)
    return _matrix([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]], is_symbolic(angle))


def rot_y(angle: Any) -> Any:
    """Rotation by ``angle`` (rad) about y.

    Args:
        angle: rad (a number or a CasADi scalar).

    Returns:
        the 3×3 rotation matrix.
    """
    c, s = _trig(angle)
    return _matrix([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], is_symbolic(angle))


def rot_z(angle: Any) -> Any:
    """Rotation by ``angle`` (rad) about z.

    Args:
        angle: rad (a number or a CasADi scalar).

    Returns:
        the 3×3 rotation matrix.
    """
    c, s = _trig(angle)
    return _matrix([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], is_symbolic(angle))


def rotation_about(axis: Any, angle: Any) -> Any:
    r"""Rodrigues' formula for a unit ``axis``: :math:`R = I + s[\hat a] + (1-c)[\hat a]^2`.

    Args:
        axis: a unit 3-vector.
        angle: rad.

    Returns:
        the 3×3 rotation matrix (CasADi when either argument is).
    """
    symbolic = is_symbolic(axis, angle)
    c, s = _trig(angle)
    K = skew(ca.DM(axis) if symbolic and not is_symbolic(axis) else axis)
    eye = ca.DM.eye(3) if symbolic else np.eye(3)
    return eye + s * K + (1.0 - c) * (K @ K)


def so3_exp(omega: Any) -> Any:
    r"""Rotation matrix of a rotation vector: :math:`\exp([\omega]_\times)`.

    .. math:: R = I + \frac{\sin\theta}{\theta}[\omega] + \frac{1-\cos\theta}{\theta^2}[\omega]^2,
              \quad \theta = \|\omega\|,

    with the Taylor series of both coefficients near :math:`\theta = 0`.

    Args:
        omega: the rotation vector, 3 values, rad.

    Returns:
        the 3×3 rotation matrix, of the same kind as ``omega``.
    """
    K = skew(omega)
    if is_symbolic(omega):
        t2 = ca.dot(omega, omega)
        t = ca.sqrt(t2 + _SMALL * _SMALL)  # never differentiated at 0 through sqrt
        small = t2 < _SMALL
        a = ca.if_else(small, 1.0 - t2 / 6.0, ca.sin(t) / t)
        b = ca.if_else(small, 0.5 - t2 / 24.0, (1.0 - ca.cos(t)) / (t * t))
        return ca.DM.eye(3) + a * K + b * (K @ K)
    t2 = float(np.dot(omega, omega))
    if t2 < _SMALL:
        a, b = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    else:
        t = np.sqrt(t2)
        a, b = np.sin(t) / t, (1.0 - np.cos(t)) / t2
    return np.eye(3) + a * K + b * (K @ K)


def so3_log(R: Any) -> Any:
    r"""Rotation vector of a rotation matrix, the inverse of :func:`so3_exp`.

    Computed through the unit quaternion :math:`[\psi; \hat n]` with :math:`\psi \ge 0`:
    :math:`\omega = 2\,\mathrm{atan2}(\|\hat n\|, \psi)\,\hat n / \|\hat n\|`, which stays
    accurate at both :math:`\theta = 0` and :math:`\theta = \pi`.

    Args:
        R: a 3×3 rotation matrix.

    Returns:
        the rotation vector, 3 values, rad (:math:`\|\omega\| \le \pi`).
    """
    return quat_to_rotvec(quat_from_matrix(R))


def quat_to_rotvec(quat: Any) -> Any:
    r"""Rotation vector of a unit quaternion ``[w, x, y, z]`` (shortest, :math:`|\theta| \le \pi`).

    Args:
        quat: a unit quaternion ``[w, x, y, z]``.

    Returns:
        the rotation vector, 3 values, rad.
    """
    w = quat[0]
    v = quat[1:4]
    if is_symbolic(quat):
        sign = ca.if_else(w < 0, -1.0, 1.0)
        w, v = sign * w, sign * v
        n2 = ca.dot(v, v)
        n = ca.sqrt(n2 + _SMALL * _SMALL)
        factor = ca.if_else(n2 < _SMALL, 2.0 / w * (1.0 - n2 / (3.0 * w * w)), 2.0 * ca.atan2(n, w) / n)
        return factor * v
    if w < 0:
        w, v = -w, -v
    n = float(np.linalg.norm(v))
    factor = 2.0 / w * (1.0 - n * n / (3.0 * w * w)) if n * n < _SMALL else 2.0 * np.arctan2(n, w) / n
    return factor * np.asarray(v, dtype=float)


def rotvec_to_quat(omega: Any) -> Any:
    r"""Unit quaternion of a rotation vector: :math:`[\cos\frac\theta2; \sin\frac\theta2\,\hat\omega]`.

    Args:
        omega: the rotation vector, 3 values, rad.

    Returns:
        the unit quaternion ``[w, x, y, z]``.
    """
    if is_symbolic(omega):
        t2 = ca.dot(omega, omega)
        t = ca.sqrt(t2 + _SMALL * _SMALL)
        k = ca.if_else(t2 < _SMALL, 0.5 - t2 / 48.0, ca.sin(0.5 * t) / t)
        return ca.vertcat(ca.cos(0.5 * t), k * omega)
    t = float(np.linalg.norm(omega))
    k = 0.5 - t * t / 48.0 if t * t < _SMALL else np.sin(0.5 * t) / t
    return np.concatenate(([np.cos(0.5 * t)], k * np.asarray(omega, dtype=float)))


def so3_right_jacobian_inverse(omega: Any) -> Any:
    r"""Inverse right Jacobian of SO(3): if :math:`\dot R = R\,[\nu]_\times` (body rate
    :math:`\nu`) and :math:`R = \exp([\omega])`, then :math:`\dot\omega = J_r^{-1}(\omega)\,\nu`.

    .. math:: J_r^{-1}(\omega) = I + \tfrac12[\omega] + c(\theta)[\omega]^2,\quad
              c = \frac{1}{\theta^2} - \frac{\cos(\theta/2)}{2\theta\sin(\theta/2)}
              \ (\to \tfrac1{12} + \tfrac{\theta^2}{720} \text{ near } 0),

    finite for :math:`0 \le \theta \le \pi`.

    Args:
        omega: the rotation vector, 3 values, rad.

    Returns:
        the 3×3 matrix, of the same kind as ``omega``.
    """
    return _jacobian_inverse(omega, 0.5)


def so3_left_jacobian_inverse(omega: Any) -> Any:
    r"""Inverse left Jacobian: for a world rate, :math:`\dot R = [\mu]_\times R`,
    :math:`\dot\omega = J_l^{-1}(\omega)\mu`; :math:`J_l^{-1}(\omega) = J_r^{-1}(-\omega)`.

    Args:
        omega: the rotation vector, 3 values, rad.

    Returns:
        the 3×3 matrix, of the same kind as ``omega``.
    """
    return _jacobian_inverse(omega, -0.5)


def _jacobian_inverse(omega: Any, half: float) -> Any:
    K = skew(omega)
    if is_symbolic(omega):
        t2 = ca.dot(omega, omega)
        t = ca.sqrt(t2 + _SMALL * _SMALL)
        c = ca.if_else(
            t2 < 1e-6, 1.0 / 12.0 + t2 / 720.0, 1.0 / (t * t) - ca.cos(0.5 * t) / (2.0 * t * ca.sin(0.5 * t))
        )
        return ca.DM.eye(3) + half * K + c * (K @ K)
    t2 = float(np.dot(omega, omega))
    if t2 < 1e-6:
        c = 1.0 / 12.0 + t2 / 720.0
    else:
        t = np.sqrt(t2)
        c = 1.0 / t2 - np.cos(0.5 * t) / (2.0 * t * np.sin(0.5 * t))
    return np.eye(3) + half * K + c * (K @ K)


def quat_from_matrix(R: Any) -> Any:
    """Unit quaternion ``[w, x, y, z]`` of a rotation matrix (Shepperd's method, w ≥ 0 when possible).

    Shepperd's method divides by the largest of ``4w², 4x², 4y², 4z²``, so it is
    accurate for every rotation, including half turns.

    Args:
        R: a 3×3 rotation matrix.

    Returns:
        the unit quaternion ``[w, x, y, z]``, 4 values.
    """
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    candidates = [
        # (largest-term indicator, quaternion built from it)
        (tr, lambda s: [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]),
        (
            R[0, 0],
            lambda s: [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s],
        ),
        (
            R[1, 1],
            lambda s: [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s],
        ),
        (
            R[2, 2],
            lambda s: [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s],
        ),
    ]
    # 4·(component)² for w, x, y, z respectively
    squares = [1.0 + tr, 1.0 + 2.0 * R[0, 0] - tr, 1.0 + 2.0 * R[1, 1] - tr, 1.0 + 2.0 * R[2, 2] - tr]
    if is_symbolic(R):
        quats = [
            ca.vertcat(*build(2.0 * ca.sqrt(ca.fmax(sq, _SMALL))))
            for (_, build), sq in zip(candidates, squares, strict=True)
        ]
        result = quats[3]
        best = squares[3]
        for k in (2, 1, 0):
            take = squares[k] >= best
            result = ca.if_else(take, quats[k], result)
            best = ca.fmax(best, squares[k])
        return result
    k = int(np.argmax(squares))
    return np.array(candidates[k][1](2.0 * np.sqrt(squares[k])), dtype=float)


def matrix_from_quat(quat: Any) -> Any:
    """Rotation matrix of a quaternion ``[w, x, y, z]`` (normalised first).

    Args:
        quat: a quaternion ``[w, x, y, z]`` (any non-zero norm).

    Returns:
        the 3×3 rotation matrix.
    """
    symbolic = is_symbolic(quat)
    norm = ca.norm_2(quat) if symbolic else np.linalg.norm(quat)
    w, x, y, z = (quat[i] / norm for i in range(4))
    return _matrix(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ],
        symbolic,
    )


def quat_multiply(a: Any, b: Any) -> Any:
    r"""Quaternion product as the notes give it (§4.4.1):

    .. math:: \begin{bmatrix}\psi_1\\ \hat n_1\end{bmatrix} *
              \begin{bmatrix}\psi_2\\ \hat n_2\end{bmatrix} =
              \begin{bmatrix}\psi_1\psi_2 - \hat n_1\cdot\hat n_2\\
              \psi_1\hat n_2 + \psi_2\hat n_1 + \hat n_1\times\hat n_2\end{bmatrix}

    Args:
        a, b: quaternions ``[w, x, y, z]``.

    Returns:
        the product :math:`a * b`, 4 values.
    """
    symbolic = is_symbolic(a, b)
    w1, w2 = a[0], b[0]
    n1, n2 = a[1:4], b[1:4]
    if symbolic:
        return ca.vertcat(w1 * w2 - ca.dot(n1, n2), w1 * n2 + w2 * n1 + ca.cross(n1, n2))
    n1, n2 = np.asarray(n1, dtype=float), np.asarray(n2, dtype=float)
    return np.concatenate(([w1 * w2 - n1 @ n2], w1 * n2 + w2 * n1 + np.cross(n1, n2)))


def quat_inverse(quat: Any) -> Any:
    r"""Inverse of a unit quaternion: :math:`[\psi; -\hat n]`.

    Args:
        quat: a unit quaternion ``[w, x, y, z]``.

    Returns:
        its inverse, 4 values.
    """
    if is_symbolic(quat):
        return ca.vertcat(quat[0], -quat[1:4])
    return np.concatenate(([quat[0]], -np.asarray(quat[1:4], dtype=float)))


def quat_difference(quat: Any, quat0: Any) -> Any:
    r"""The rotation taking ``quat0`` to ``quat``: :math:`\Delta q = q * q_0^{-1}` (notes §4.4.1).

    It satisfies :math:`\Delta q * q_0 = q`; as a matrix it is :math:`R\,R_0^T`.

    Args:
        quat: the unit quaternion :math:`q`, ``[w, x, y, z]``.
        quat0: the unit quaternion :math:`q_0`.

    Returns:
        :math:`\Delta q`, 4 values.
    """
    return quat_multiply(quat, quat_inverse(quat0))


_AXES = {"x": rot_x, "y": rot_y, "z": rot_z}


def _parse_sequence(sequence: str) -> tuple[str, bool]:
    axes = sequence.lower()
    if len(axes) != 3 or set(axes) != {"x", "y", "z"} or not (sequence.isupper() or sequence.islower()):
        raise InvalidInputError(
            f"sequence must be three distinct axes, all upper case (Euler, intrinsic) or all "
            f"lower case (fixed, extrinsic), e.g. 'ZYX' or 'xyz'; got {sequence!r}"
        )
    return axes, sequence.isupper()


def euler_to_matrix(angles: Any, sequence: str = "ZYX") -> Any:
    r"""Rotation matrix of an angle set.

    Upper case is an Euler set (intrinsic, about the moving axes): ``"ZYX"`` with
    angles :math:`[\alpha, \beta, \gamma]` gives :math:`R_z(\alpha)R_y(\beta)R_x(\gamma)`,
    the notes' 3-2-1 set. Lower case is a fixed-angle set (extrinsic, about the
    world axes): ``"xyz"`` gives :math:`R_z(\gamma)R_y(\beta)R_x(\alpha)`, URDF's rpy.
    Only Tait–Bryan sequences (three distinct axes) are accepted.

    Args:
        angles: three angles, rad, in the order of ``sequence``.
        sequence: three distinct axes, upper case (intrinsic) or lower case (extrinsic).

    Returns:
        the 3×3 rotation matrix.

    Raises:
        InvalidInputError: a sequence that is not a Tait–Bryan set.
    """
    axes, intrinsic = _parse_sequence(sequence)
    factors = [_AXES[axis](angles[i]) for i, axis in enumerate(axes)]
    if not intrinsic:
        factors.reverse()
    return factors[0] @ factors[1] @ factors[2]


def matrix_to_euler(R: Any, sequence: str = "ZYX") -> Any:
    r"""Angle set of a rotation matrix, the inverse of :func:`euler_to_matrix`.

    For the intrinsic product :math:`R_i(a)R_j(b)R_k(c)` with parity :math:`s = \pm1`
    of the permutation :math:`(i, j, k)`:
    :math:`b = \arcsin(s R_{ik})`, :math:`a = \mathrm{atan2}(-s R_{jk}, R_{kk})`,
    :math:`c = \mathrm{atan2}(-s R_{ij}, R_{ii})`. At :math:`|b| = \pi/2` (gimbal lock)
    the split between a and c is arbitrary; the numpy path then sets c = 0 and
    :math:`a = \mathrm{atan2}(s R_{kj}, R_{jj})`.

    Args:
        R: a 3×3 rotation matrix.
        sequence: as for :func:`euler_to_matrix`.

    Returns:
        the three angles, rad.

    Raises:
        InvalidInputError: a sequence that is not a Tait–Bryan set.
    """
    axes, intrinsic = _parse_sequence(sequence)
    if not intrinsic:
        axes = axes[::-1]
    i, j, k = ("xyz".index(a) for a in axes)
    s = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    if is_symbolic(R):
        b = ca.asin(ca.fmin(1.0, ca.fmax(-1.0, s * R[i, k])))
        a = ca.atan2(-s * R[j, k], R[k, k])
        c = ca.atan2(-s * R[i, j], R[i, i])
        return ca.vertcat(a, b, c) if intrinsic else ca.vertcat(c, b, a)
    b = np.arcsin(np.clip(s * R[i, k], -1.0, 1.0))
    if abs(s * R[i, k]) > 1.0 - 1e-12:  # gimbal lock: put all of the free rotation in a
        a, c = np.arctan2(s * R[k, j], R[j, j]), 0.0
    else:
        a = np.arctan2(-s * R[j, k], R[k, k])
        c = np.arctan2(-s * R[i, j], R[i, i])
    return np.array([a, b, c]) if intrinsic else np.array([c, b, a])


def rpy_to_matrix(rpy: Any) -> Any:
    """URDF's roll-pitch-yaw: fixed angles about x, y, z, :math:`R_z(y)R_y(p)R_x(r)`.

    Args:
        rpy: roll, pitch, yaw, rad.

    Returns:
        the 3×3 rotation matrix.
    """
    return euler_to_matrix(rpy, "xyz")


def matrix_to_rpy(R: Any) -> Any:
    """Inverse of :func:`rpy_to_matrix`.

    Args:
        R: a 3×3 rotation matrix.

    Returns:
        roll, pitch, yaw, rad.
    """
    return matrix_to_euler(R, "xyz")


def transform(R: Any = None, p: Any = None) -> Any:
    """Homogeneous transform from a rotation (default identity) and a translation (default zero).

    Args:
        R: a 3×3 rotation matrix (default identity).
        p: a translation, 3 values, m (default zero).

    Returns:
        the 4×4 homogeneous transform.
    """
    symbolic = is_symbolic(R, p)
    if symbolic:
        R = ca.DM.eye(3) if R is None else R
        p = ca.DM.zeros(3) if p is None else p
        return ca.vertcat(ca.horzcat(R, p), ca.DM([[0.0, 0.0, 0.0, 1.0]]))
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def translation(p: Any) -> Any:
    """Pure translation transform.

    Args:
        p: the translation, 3 values, m.

    Returns:
        the 4×4 homogeneous transform.
    """
    return transform(None, p)


def random_transform(rng: np.random.Generator, spread: float = 1.0) -> np.ndarray:
    """A random rigid transform: a rotation uniform over SO(3) (a normalised Gaussian
    quaternion) and a translation with Gaussian coordinates of deviation ``spread`` (m).

    Args:
        rng: the random generator.
        spread: the translation's standard deviation per coordinate, m.

    Returns:
        numpy.ndarray: the 4×4 transform.
    """
    quat = rng.normal(size=4)
    T = np.eye(4)
    T[:3, :3] = matrix_from_quat(quat / np.linalg.norm(quat))
    T[:3, 3] = rng.normal(size=3) * spread
    return T


def transform_inverse(T: Any) -> Any:
    r""":math:`T^{-1} = \begin{bmatrix}R^T & -R^T p\\0 & 1\end{bmatrix}`.

    Args:
        T: a 4×4 rigid transform.

    Returns:
        its 4×4 inverse.
    """
    R, p = T[:3, :3], T[:3, 3]
    return transform(R.T, -(R.T @ p))


OrientationError = Literal["rotation_vector", "quaternion"]


def orientation_error(R: Any, R_target: Any, kind: OrientationError = "rotation_vector") -> Any:
    r"""Orientation error of ``R`` towards ``R_target``, in the world frame.

    ``"rotation_vector"``: :math:`\log(R_d R^T)`. ``"quaternion"``: twice the vector
    part :math:`\hat n` of :math:`\Delta q = q_d * q^{-1}` (notes §4.4.1), sign chosen so
    that :math:`\psi \ge 0`; doubled so that for small errors both kinds agree.

    Args:
        R: the current 3×3 rotation.
        R_target: the target 3×3 rotation :math:`R_d`.
        kind: ``"rotation_vector"`` or ``"quaternion"``.

    Returns:
        the error, 3 values, rad (for small errors).

    Raises:
        InvalidInputError: an unknown ``kind``.
    """
    if kind == "rotation_vector":
        return so3_log(R_target @ R.T)
    if kind == "quaternion":
        dq = quat_difference(quat_from_matrix(R_target), quat_from_matrix(R))
        if is_symbolic(dq):
            return 2.0 * ca.if_else(dq[0] < 0, -1.0, 1.0) * dq[1:4]
        return 2.0 * np.sign(dq[0] if dq[0] != 0 else 1.0) * dq[1:4]
    raise InvalidInputError(f"orientation error kind must be 'rotation_vector' or 'quaternion', got {kind!r}")


def pose_error(T: Any, T_target: Any, kind: OrientationError = "rotation_vector") -> Any:
    r"""Six-vector pose error ``[p_d - p; orientation_error(R, R_d)]`` (world frame).

    Symbolic poses give an expression; numeric ones are evaluated by one compiled call
    (the same expression, built once per kind).

    Args:
        T: the current 4×4 pose.
        T_target: the target 4×4 pose.
        kind: the orientation error, as for :func:`orientation_error`.

    Returns:
        the error, 6 values, m (position) then rad (orientation).

    Raises:
        InvalidInputError: an unknown ``kind``.
    """
    if is_symbolic(T, T_target):
        return ca.vertcat(T_target[:3, 3] - T[:3, 3], orientation_error(T[:3, :3], T_target[:3, :3], kind))
    if kind not in ("rotation_vector", "quaternion"):
        orientation_error(np.eye(3), np.eye(3), kind)  # raises, naming the kind
    error = _pose_error_function(kind)
    error.inputs[0][...] = np.asarray(T, dtype=float).reshape(16)
    error.inputs[1][...] = np.asarray(T_target, dtype=float).reshape(16)
    error.trigger()
    return error.outputs["e"][:, 0].copy()


@functools.cache
def _pose_error_function(kind: OrientationError) -> Any:
    a, b = ca.SX.sym("T", 16), ca.SX.sym("T_target", 16)
    T, T_target = ca.reshape(a, 4, 4).T, ca.reshape(b, 4, 4).T
    e = pose_error(T, T_target, kind)
    return CompiledFunction(dense_function(f"qpik_pose_error_{kind}", [a, b], {"e": e}))
