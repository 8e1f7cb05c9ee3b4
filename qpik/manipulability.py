r"""Manipulability measures, singular directions, null spaces and pseudo-inverses (notes §4).

All take a Jacobian ``J`` (m×n, any frame: singularities do not depend on the frame)
and work from its singular values :math:`\sigma_1 \ge \dots \ge \sigma_r`,
:math:`r = \min(m, n)`.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from qpik._checks import finite_array, non_negative, positive
from qpik.exceptions import InvalidInputError

ManipulabilityKind = Literal["yoshikawa", "condition", "min_singular_value", "inverse_condition"]
PinvMethod = Literal["moore-penrose", "damped", "svd"]


def _matrix(J: Any) -> np.ndarray:
    J = finite_array(J, "J")
    if J.ndim != 2 or 0 in J.shape:
        raise InvalidInputError(f"J must be a non-empty 2-D matrix, got shape {J.shape}")
    return J


def manipulability(J: Any, kind: ManipulabilityKind = "yoshikawa") -> float:
    r"""How far ``J`` is from losing rank.

    - ``"yoshikawa"``: :math:`\sqrt{\det(J J^T)}` (= :math:`\prod\sigma_i` when m ≤ n, 0 when m > n);
    - ``"condition"``: :math:`\sigma_1/\sigma_r` (∞ at a singularity);
    - ``"inverse_condition"``: :math:`\sigma_r/\sigma_1` in [0, 1];
    - ``"min_singular_value"``: :math:`\sigma_r`.

    Args:
        J: a Jacobian, shape ``(m, n)`` (e.g. :meth:`qpik.Robot.jacobian`, or the rows
            :meth:`qpik.Robot.twist_rows` names).
        kind: one of the measures above.

    Returns:
        float: the measure, in the units of J's singular values (m per rad for the linear
        rows of an arm's Jacobian; unitless for ``"condition"`` and ``"inverse_condition"``).

    Raises:
        InvalidInputError: J is not a finite non-empty matrix, or ``kind`` is unknown.
    """
    J = _matrix(J)
    sigma = np.linalg.svd(J, compute_uv=False)
    if kind == "yoshikawa":
        return float(np.prod(sigma)) if J.shape[0] <= J.shape[1] else 0.0
    if kind == "min_singular_value":
        return float(sigma[-1])
    if kind == "condition":
        return float(sigma[0] / sigma[-1]) if sigma[-1] > 0 else float("inf")
    if kind == "inverse_condition":
        return float(sigma[-1] / sigma[0]) if sigma[0] > 0 else 0.0
    raise InvalidInputError(f"kind must be one of {ManipulabilityKind.__args__}, got {kind!r}")


def singular_directions(J: Any, tol: float = 1e-6) -> np.ndarray:
    r"""Unit task-space directions the arm cannot move in: an m×k matrix whose columns span
    the left null space of ``J`` (left singular vectors with :math:`\sigma < \text{tol}`,
    plus those beyond the rank when m > n). k = 0 away from singularities.

    Args:
        J: a Jacobian, shape ``(m, n)``.
        tol: singular values below ``tol`` (absolute, J's units) count as lost.

    Returns:
        numpy.ndarray: shape ``(m, k)``, orthonormal columns.

    Raises:
        InvalidInputError: J is not a finite non-empty matrix, or ``tol`` < 0.
    """
    J = _matrix(J)
    tol = non_negative(tol, "tol")
    U, sigma, _ = np.linalg.svd(J)
    lost = np.ones(J.shape[0], dtype=bool)
    lost[: sigma.size] = sigma < tol
    return U[:, lost]


def nullspace(J: Any, rcond: float = 1e-10) -> np.ndarray:
    r"""Orthonormal basis (n×k) of the null space :math:`N(J)`: the joint rates that do not
    move the task (the notes' self-motion, §3.0.1).

    Args:
        J: a Jacobian, shape ``(m, n)``.
        rcond: singular values below ``rcond`` · :math:`\sigma_1` count as zero (> 0).

    Returns:
        numpy.ndarray: shape ``(n, k)``, orthonormal columns (k = n − rank).

    Raises:
        InvalidInputError: J is not a finite non-empty matrix, or ``rcond`` ≤ 0.
    """
    J = _matrix(J)
    rcond = positive(rcond, "rcond")
    _, sigma, Vt = np.linalg.svd(J)
    rank = int(np.count_nonzero(sigma > rcond * sigma[0])) if sigma.size else 0
    return Vt[rank:].T.copy()


def pinv(J: Any, method: PinvMethod = "damped", damping: float = 1e-4, rcond: float = 1e-6) -> np.ndarray:
    r"""A pseudo-inverse of ``J`` (n×m), the three of the notes (§4.3):

    - ``"moore-penrose"``: :math:`J^T (J J^T)^{-1}` for a wide J
      (:math:`(J^T J)^{-1} J^T` for a tall one); the minimum-norm solution of
      :math:`J\dot q = \dot x`. Raises :class:`~qpik.InvalidInputError` at a
      singularity, where it does not exist.
    - ``"damped"``: :math:`J^T (J J^T + \lambda I)^{-1}` (= :math:`(J^T J + \lambda I)^{-1} J^T`,
      used for a tall J) with :math:`\lambda` = ``damping`` > 0; its norm is bounded by
      :math:`1/(2\sqrt\lambda)` everywhere, singular poses included.
    - ``"svd"``: :math:`V \Sigma^{+} U^T`, dropping singular values below
      ``rcond`` · :math:`\sigma_1`.

    Args:
        J: a Jacobian, shape ``(m, n)``.
        method: ``"moore-penrose"``, ``"damped"`` or ``"svd"``.
        damping: :math:`\lambda` > 0 for ``"damped"``, in the units of :math:`J J^T`
            (m² for linear rows of an arm's Jacobian).
        rcond: the relative cut-off (> 0) for ``"svd"``.

    Returns:
        numpy.ndarray: shape ``(n, m)``.

    Raises:
        InvalidInputError: J is not a finite non-empty matrix, ``method`` is unknown,
            ``damping`` or ``rcond`` is not positive, or J is singular for
            ``"moore-penrose"``.
    """
    J = _matrix(J)
    m, n = J.shape
    if method == "moore-penrose":
        wide = m <= n
        gram = J @ J.T if wide else J.T @ J
        if np.linalg.cond(gram) > 1e12:
            raise InvalidInputError(
                "J is singular (rank-deficient), so its Moore-Penrose formula has no inverse; "
                "use method='damped' or 'svd'"
            )
        return J.T @ np.linalg.inv(gram) if wide else np.linalg.inv(gram) @ J.T
    if method == "damped":
        lam = positive(damping, "damping")
        if m <= n:
            return np.linalg.solve(J @ J.T + lam * np.eye(m), J).T
        return np.linalg.solve(J.T @ J + lam * np.eye(n), J.T)  # same matrix, smaller system
    if method == "svd":
        U, sigma, Vt = np.linalg.svd(J, full_matrices=False)
        keep = sigma >= positive(rcond, "rcond") * sigma[0]
        inv = np.where(keep, 1.0 / np.where(keep, sigma, 1.0), 0.0)
        return (Vt.T * inv) @ U.T
    raise InvalidInputError(f"method must be one of {PinvMethod.__args__}, got {method!r}")
