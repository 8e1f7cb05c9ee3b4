"""ProxQP (proxsuite, dense) with a persistent workspace, warm-started from the last result."""

from __future__ import annotations

import numpy as np
import proxsuite

from qpik.solvers.base import QP, BackendError, QPSolver

_OUT = proxsuite.proxqp.QPSolverOutput


OBJECTIVE = 100.0  # a verdict of infeasible is checked with the objective this far below its largest entry
PRIMAL_INFEASIBLE = 1e-6  # ProxQP's infeasibility threshold in that check (its default 1e-4)
MAX_ITER = 200  # ProxQP's iterations (its default 10,000); a step's QP takes 10-30
_CHECKED = (_OUT.PROXQP_PRIMAL_INFEASIBLE, _OUT.PROXQP_MAX_ITER_REACHED)
CHECK_ITER = 100  # ProxQP's iterations in that check, which solved the QPs it is for in 10-30


class ProxsuiteSolver(QPSolver):
    r"""proxsuite dense backend: ``init`` once, then ``update`` + ``solve`` every step;
    the equality rows go in as ProxQP's equalities, the bounds as its box.

    A verdict of primal infeasibility, or a solve stopped at :data:`MAX_ITER` iterations,
    is checked by one more cold solve with the objective
    divided by :math:`s = 100\max(1, \|H\|_\infty, \|g\|_\infty)` (:data:`OBJECTIVE`),
    which leaves the minimiser as it is and keeps ProxQP's multipliers small against its
    penalties, and a finer threshold (:data:`PRIMAL_INFEASIBLE`). A target far out of
    reach gives a gradient of thousands against a Hessian near 1, and with it ProxQP took
    the growth of its multipliers for a certificate of infeasibility on QPs with room to
    spare (UR5e collision soak under acceleration limits: 398 ``PRIMAL_INFEASIBLE`` in
    3,000 steps, each QP solved by DAQP with 26 mm/s of room on every row; one of them
    kept a single row and the box and still was, at s = 1 × the largest entry; 10 × solved
    it, 100 × keeps a margin, its answer 2e-11 from DAQP's). Every solve scaled so would
    lose accuracy where H is nearly singular (a task of weight 0: 5e-4 rad/s off), so only
    the check is, and it stops at :data:`CHECK_ITER` iterations (where the QP is
    infeasible indeed, it may find no certificate at the finer threshold: the referee
    then says so). A QP infeasible indeed that ProxQP does not see as such ran to its
    own cap of 10,000 iterations (14 s); at 200, with the check, the Panda collision
    soak's two levels under acceleration limits solve every QP at 1.3 ms a step, where
    ProxQP's own settings took 82 ms, and 200 without the check left 142 SolverErrors."""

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
        if solver.results.info.status in _CHECKED:  # checked (class docstring)
            largest = max(1.0, float(np.abs(qp.H).max(initial=0.0)), float(np.abs(qp.g).max(initial=0.0)))
            solver = self._setup(qp, OBJECTIVE * largest)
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

    def _setup(self, qp: QP, scale: float = 1.0) -> proxsuite.proxqp.dense.QP:
        """A cold workspace solved, its objective divided by ``scale`` (above 1: with the
        finer infeasibility threshold of the check, see the class docstring)."""
        n, r, e = qp.sizes
        A, b, C, l, u = self._data(qp)
        solver = proxsuite.proxqp.dense.QP(n, e, r, True)
        solver.settings.eps_abs = self.eps_abs
        solver.settings.eps_rel = 0.0
        solver.settings.max_iter = MAX_ITER
        defaults = solver.settings.eps_primal_inf, solver.settings.max_iter
        if scale > 1.0:
            solver.settings.eps_primal_inf, solver.settings.max_iter = PRIMAL_INFEASIBLE, CHECK_ITER
        solver.settings.verbose = False
        solver.init(qp.H / scale, qp.g / scale, A, b, C, l, u, qp.lb, qp.ub)
        solver.solve()
        solver.settings.eps_primal_inf, solver.settings.max_iter = defaults  # the next solves: ProxQP's own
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
