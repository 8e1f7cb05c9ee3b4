r"""The command that comes closest to meeting rows no command meets: what a relaxed step admits.

When the rows of relaxable constraints (collision pairs) and the joint bounds leave no
command, a relaxed step widens those rows to admit one command :math:`\dot q^\circ`
and solves again. Standing still (the rate nearest 0 in the bounds) is a poor choice
under acceleration limits: braking every joint at once can close a pair faster than the
last command did (a joint that was carrying the link away slows down too), and every row
widened to what it admits lets the tasks drive the arm on at that pace. The command
taken instead meets the rows as nearly as the bounds allow, in least squares of their
shortfall, and is the nearest to standing still among those:

.. math:: \dot q^\circ = \arg\min_{lb \le \dot q \le ub,\ s}\ \|s\|^2
          + \epsilon\,\|\dot q - \dot q_0\|^2
          \quad\text{s.t.}\quad l_W \le C_W\dot q + s \le u_W,\ \ l_H \le C_H\dot q \le u_H,
          \ \ A\dot q = b

with W the relaxable rows (each with its shortfall s, m/s for a unit collision row), H
the others (kept whole), :math:`\dot q_0 = \min(\max(0, lb), ub)` and ε = :data:`NEAREST`.
A pair that no command keeps from approaching then brakes as hard as the joints allow,
and pairs that compete for the same joints share the shortfall.
"""

from __future__ import annotations

import numpy as np

from qpik.solvers import make_solver
from qpik.solvers.base import QP, QPSolver

NEAREST = 1e-6  # ε: the weight of the distance to standing still against the shortfall's


class Shortfall:
    """A DAQP workspace for :math:`\\dot q^\\circ` (see the module docstring), made on first use."""

    def __init__(self) -> None:
        self._solver: QPSolver | None = None

    def closest(self, qp: QP, relaxable: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
        """The command :math:`\\dot q^\\circ` for ``qp``'s rows (``relaxable``: which may fall
        short) within ``lb ≤ q̇ ≤ ub``.

        Args:
            qp: the level's QP (its rows, and its equalities).
            relaxable: bool, shape ``(rows,)``.
            lb, ub: the joint bounds, shape ``(n,)``.

        Returns:
            numpy.ndarray: shape ``(n,)``.

        Raises:
            InfeasibleError: the rows that may not fall short and the bounds admit no command.
        """
        n, m = qp.g.size, int(np.count_nonzero(relaxable))
        still = np.minimum(np.maximum(0.0, lb), ub)
        slack = np.zeros((qp.l.size, m))
        slack[np.flatnonzero(relaxable), np.arange(m)] = 1.0
        infinite = np.full(m, np.inf)
        problem = QP(
            H=np.diag(np.r_[np.full(n, NEAREST), np.ones(m)]),
            g=np.r_[-NEAREST * still, np.zeros(m)],
            lb=np.r_[lb, -infinite],
            ub=np.r_[ub, infinite],
            C=np.hstack([qp.C, slack]),
            l=qp.l.copy(),
            u=qp.u.copy(),
            A=np.hstack([qp.A, np.zeros((qp.b.size, m))]),
            b=qp.b.copy(),
        )
        if self._solver is None:
            self._solver = make_solver("daqp")
        return np.clip(self._solver.solve(problem)[:n], lb, ub)
