"""OSQP with a persistent, warm-started workspace; matrices updated in place."""

from __future__ import annotations

import numpy as np
import osqp
import scipy.sparse as sp

from qpik.solvers.base import QP, BackendError, QPSolver

_OK = {osqp.SolverStatus.OSQP_SOLVED.value}
_INACCURATE = osqp.SolverStatus.OSQP_SOLVED_INACCURATE.value
_INFEASIBLE = {
    osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE.value,
    osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE_INACCURATE.value,
}


class OsqpSolver(QPSolver):
    r"""OSQP backend. Bounds become identity rows and equalities rows with :math:`l = u`:
    the constraint matrix is :math:`[I; C; A]` with a dense pattern, so each step only
    rewrites its values (``update(Px=..., Ax=...)``). Tolerances default to 1e-9
    (polishing is off: it prints). ``max_iter`` caps a solve: most take a few hundred
    iterations, a few near-degenerate ones tens of thousands. A QP with equality rows is
    a lower priority level, which the controller can fall back from (keeping the higher
    levels' rates), so it gets ``max_iter_frozen`` instead: ADMM may never converge on a
    nearly dependent set of frozen rows, and waiting for it would cost milliseconds."""

    name = "osqp"

    def __init__(self, eps: float = 1e-9, max_iter: int = 100_000, max_iter_frozen: int = 4_000) -> None:
        super().__init__()
        self.eps = eps
        self.max_iter = max_iter
        self.max_iter_frozen = max_iter_frozen
        self._solver: osqp.OSQP | None = None

    def reset(self) -> None:
        super().reset()
        self._solver = None

    def _solve(self, qp: QP, fresh: bool) -> np.ndarray:
        n, r, e = qp.sizes
        if fresh:
            rows, cols = np.triu_indices(n)
            order = np.lexsort((rows, cols))  # column-major: CSC order of the upper triangle
            self._upper = (rows[order], cols[order])
            self._ax = np.ones((n, 1 + r + e))  # per column: the identity entry, then C's, then A's
            self._lu = (np.empty(n + r + e), np.empty(n + r + e))
        Px = qp.H[self._upper]
        self._ax[:, 1 : 1 + r] = qp.C.T
        self._ax[:, 1 + r :] = qp.A.T
        low, up = self._lu
        low[:n], low[n : n + r], low[n + r :] = qp.lb, qp.l, qp.b
        up[:n], up[n : n + r], up[n + r :] = qp.ub, qp.u, qp.b
        if fresh:
            P = sp.csc_matrix((Px, self._upper), shape=(n, n))
            pattern = sp.csc_matrix(np.vstack((np.eye(n), np.ones((r + e, n)))))
            M = sp.csc_matrix((self._ax.ravel(), pattern.indices, pattern.indptr), shape=(n + r + e, n))
            solver = osqp.OSQP()
            solver.setup(
                P=P,
                q=qp.g,
                A=M,
                l=low,
                u=up,
                verbose=False,
                eps_abs=self.eps,
                eps_rel=self.eps,
                polishing=False,
                max_iter=self.max_iter if e == 0 else self.max_iter_frozen,
                warm_starting=True,
            )
            self._solver = solver
        else:
            assert self._solver is not None
            self._solver.update(Px=Px, Ax=self._ax.ravel(), q=qp.g, l=low, u=up)
        result = self._solver.solve(raise_error=False)
        self.status = result.info.status
        self.iterations = int(result.info.iter)
        self.solve_time = float(result.info.solve_time)
        # degenerate problems (a lower priority level whose frozen rows and active bounds
        # over-determine q̇) end "inaccurate" with a tiny residual: that answer is good
        accurate = result.info.status_val == _INACCURATE and result.info.prim_res < 1e-7
        if result.info.status_val not in _OK and not accurate:
            raise BackendError(self.status, infeasible=result.info.status_val in _INFEASIBLE)
        return np.asarray(result.x, dtype=float)
