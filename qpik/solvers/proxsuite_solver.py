"""ProxQP (proxsuite, dense) with a persistent workspace, warm-started from the last result."""

from __future__ import annotations

import numpy as np
import proxsuite

from qpik.solvers.base import QP, BackendError, QPSolver

_OUT = proxsuite.proxqp.QPSolverOutput


class ProxsuiteSolver(QPSolver):
    """proxsuite dense backend: ``init`` once, then ``update`` + ``solve`` every step;
    the equality rows go in as ProxQP's equalities, the bounds as its box."""

    name = "proxsuite"

    def __init__(self, eps_abs: float = 1e-9) -> None:
        super().__init__()
        self.eps_abs = eps_abs
        self._qp: proxsuite.proxqp.dense.QP | None = None

    def reset(self) -> None:
        super().reset()
        self._qp = None

    def _solve(self, qp: QP, fresh: bool) -> np.ndarray:
        solver = self._setup(qp) if fresh or self._qp is None else self._update(qp)
        if solver.results.info.status != _OUT.PROXQP_SOLVED and not fresh:
            # warm-started from a result whose rows have since changed a lot (a collision
            # row switched on), ProxQP can report infeasible or stall where a cold start
            # solves: one cold start before giving up
            solver = self._setup(qp)
        info = solver.results.info
        self.status = str(info.status).rsplit(".", 1)[-1]
        self.iterations = int(info.iter)
        self.solve_time = float(info.solve_time) * 1e-6
        if info.status != _OUT.PROXQP_SOLVED:
            raise BackendError(self.status, infeasible=info.status == _OUT.PROXQP_PRIMAL_INFEASIBLE)
        return solver.results.x.copy()

    @staticmethod
    def _data(qp: QP) -> tuple[np.ndarray | None, ...]:
        _, r, e = qp.sizes
        A, b = (qp.A, qp.b) if e else (None, None)
        C, l, u = (qp.C, qp.l, qp.u) if r else (None, None, None)
        return A, b, C, l, u

    def _setup(self, qp: QP) -> proxsuite.proxqp.dense.QP:
        n, r, e = qp.sizes
        A, b, C, l, u = self._data(qp)
        solver = proxsuite.proxqp.dense.QP(n, e, r, True)
        solver.settings.eps_abs = self.eps_abs
        solver.settings.eps_rel = 0.0
        solver.settings.verbose = False
        solver.init(qp.H, qp.g, A, b, C, l, u, qp.lb, qp.ub)
        solver.solve()
        # switched on only after a first solve: proxsuite 0.8 crashes warm-starting
        # from a workspace that has never been solved when there are rows
        solver.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        self._qp = solver
        return solver

    def _update(self, qp: QP) -> proxsuite.proxqp.dense.QP:
        A, b, C, l, u = self._data(qp)
        solver = self._qp
        assert solver is not None
        solver.update(H=qp.H, g=qp.g, A=A, b=b, C=C, l=l, u=u, l_box=qp.lb, u_box=qp.ub)
        solver.solve()
        return solver
