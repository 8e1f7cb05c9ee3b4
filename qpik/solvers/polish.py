r"""Polishing an approximate QP solution to the exact one, by its active set.

Interior-point and splitting backends stop at a tolerance on the objective gap and the
residuals. Where the cost is nearly flat (a redundant arm whose only cost along its
nullspace is the 1e-9 regularisation) that leaves x anywhere along the flat directions
within the tolerance: Clarabel returned 0.68 rad/s for a Panda whose target was its
current pose, the analytic centre of its wide position bounds rather than the minimiser
0, and with tighter tolerances it reported "AlmostSolved" instead.

From such an x, the rows within ``τ`` of a side are taken as the active set
:math:`\mathcal A`, and the equality-constrained QP

.. math:: \begin{bmatrix} H & A_{\mathcal A}^T \\ A_{\mathcal A} & 0 \end{bmatrix}
          \begin{bmatrix} x \\ \lambda \end{bmatrix} = \begin{bmatrix} -g \\ b_{\mathcal A} \end{bmatrix}

is solved exactly (least squares, so a dependent active set does no harm). The result
is taken when it is the optimum of the full problem (the KKT conditions, sufficient
for a convex QP): the system holds, every row holds, and every active inequality's
multiplier is ≥ 0, the sign of a constraint that pushes; otherwise
``None`` and the caller keeps the backend's own answer.
"""

from __future__ import annotations

import numpy as np

_ACTIVE = 1e-6  # relative distance to a side within which a row counts as active
_HOLDS = 1e-9  # relative slack allowed in the polished point's rows and multipliers


def polish(
    H: np.ndarray, g: np.ndarray, G: np.ndarray, h: np.ndarray, A: np.ndarray, b: np.ndarray, x: np.ndarray
) -> np.ndarray | None:
    """The exact minimiser of ½xᵀHx + gᵀx s.t. Gx ≤ h, Ax = b, from an approximate ``x``
    (see the module docstring), or None when the active set read off ``x`` is not the
    optimal one."""
    scale = 1.0 + np.abs(h)
    active = h - G @ x <= _ACTIVE * scale
    rows = np.vstack((A, G[active]))
    sides = np.concatenate((b, h[active]))
    n, m = g.size, sides.size
    kkt = np.zeros((n + m, n + m))
    kkt[:n, :n], kkt[:n, n:], kkt[n:, :n] = H, rows.T, rows
    rhs = np.concatenate((-g, sides))
    solution = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
    x_exact, multipliers = solution[:n], solution[n + b.size :]
    if not np.all(np.isfinite(solution)):
        return None
    if np.linalg.norm(kkt @ solution - rhs) > _HOLDS * (1.0 + np.linalg.norm(rhs)):
        return None  # the active set read off x is inconsistent: not the optimum's
    holds = np.all(G @ x_exact <= h + _HOLDS * scale) and np.allclose(A @ x_exact, b, rtol=0.0, atol=_HOLDS)
    pushing = np.all(multipliers >= -_HOLDS * (1.0 + np.abs(multipliers).max(initial=0.0)))
    return x_exact if holds and pushing else None
