r"""Damped least squares (Levenberg–Marquardt) with an error-dependent damping.

.. math:: \Delta q = (A^T A + \lambda I)^{-1} A^T e,\qquad \lambda = \mu\, E + \bar\lambda,
          \quad E = \tfrac12 e^T e

(Chan & Lawrence's choice of :math:`\lambda` proportional to the error, with Sugihara's
floor :math:`\bar\lambda`). A joint at a limit that the step would push further out is
held there and the step solved again for the other joints; what remains is clipped to
the limits. The same compiled
call evaluates the error where the step leads: a step that raises :math:`E` is not
taken and the damping grows tenfold; one that lowers it is taken and the damping
halves (not below 1e-3). Far from the target the damping keeps steps short; near it
the method is Gauss–Newton and converges quadratically.
"""

from __future__ import annotations

import casadi as ca

from qpik.ik.iteration import IterativeMethod
from qpik.robot import Robot

FLOOR = 1e-9  # λ̄
_GIVE_UP = 1e12  # a damping scale this large means no step lowers the error: stalled
_AT_LIMIT = 1e-9  # rad (or m) from a limit: at it


class DampedLeastSquares(IterativeMethod):
    name = "dls"

    def step(
        self, robot: Robot, error: ca.Function, q: ca.SX, T: ca.SX, lo: ca.SX, hi: ca.SX, mu: ca.SX
    ) -> tuple[ca.SX, ca.SX, ca.SX]:
        e, A = error(q, T)
        energy = 0.5 * ca.dot(e, e)
        damping = (mu * energy + FLOOR) * ca.SX.eye(robot.n)
        H, g = A.T @ A, A.T @ e
        dq = _spd_solve(H + damping, g)
        # joints at a limit that the step pushes further out are held, and the step is
        # solved again for the others (the limit becomes an active bound, not a clip)
        held = ca.logic_or(
            ca.logic_and(q <= lo + _AT_LIMIT, dq < 0), ca.logic_and(q >= hi - _AT_LIMIT, dq > 0)
        )
        D = ca.diag(1.0 - held)
        dq = D @ _spd_solve(D @ H @ D + damping, D @ g)
        candidate = ca.fmin(ca.fmax(q + dq, lo), hi)
        e_next, _ = error(candidate, T)
        better = 0.5 * ca.dot(e_next, e_next) < energy
        q_next = ca.if_else(better, candidate, q)
        mu_next = ca.if_else(better, ca.fmax(0.5 * mu, 1e-3), 10.0 * mu)
        size = ca.if_else(mu_next > _GIVE_UP, 0.0, ca.norm_inf(candidate - q) + ca.if_else(better, 0.0, 1.0))
        return q_next, mu_next, size


def _spd_solve(M: ca.SX, b: ca.SX) -> ca.SX:
    """:math:`M^{-1}b` for a symmetric positive definite M (the damping makes it so), by
    Cholesky, :math:`M = R^TR`: a third of the arithmetic of CasADi's QR-based ``solve``."""
    R = ca.chol(M)
    return ca.solve(R, ca.solve(R.T, b))
