"""qpOASES that stops at a time budget, for the MPC's constrained QPs.

qpOASES takes a limit on its CPU time for each (hot-started) solve; a solve that reaches
it stops with its iterate unfinished. :class:`BudgetedQpoases` sets that limit and turns
the unfinished answer into :class:`OverBudgetError`, so that the MPC falls back to the last
plan instead of asking qpOASES again (which the plain backend does to learn its verdict).
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from qpik.exceptions import SolverError
from qpik.solvers.base import QP
from qpik.solvers.qpoases_solver import _OPTIONS, QpoasesSolver, _quiet


class OverBudgetError(SolverError):
    """A solve stopped at its time budget."""


class BudgetedQpoases(QpoasesSolver):
    """:class:`~qpik.solvers.qpoases_solver.QpoasesSolver` with qpOASES's CPU-time limit
    ``budget`` (s) on every solve."""

    def __init__(self, budget: float) -> None:
        super().__init__()
        self.budget = float(budget)

    def _setup(self, n: int, m: int) -> None:
        options = _OPTIONS | {"CPUtime": self.budget, "nWSR": 100_000}
        with _quiet():
            solver = ca.conic(
                "qpoases", "qpoases", {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)}, options
            )
            buffer, self._trigger = solver.buffer()
        self._in = {solver.name_in(i): np.zeros(solver.nnz_in(i)) for i in range(solver.n_in())}
        self._out = {solver.name_out(i): np.zeros(solver.nnz_out(i)) for i in range(solver.n_out())}
        for i, array in enumerate(self._in.values()):
            buffer.set_arg(i, memoryview(array))  # type: ignore[call-arg, arg-type]
        for i, array in enumerate(self._out.values()):
            buffer.set_res(i, memoryview(array))  # type: ignore[call-arg, arg-type]
        self._buffer, self._solver = buffer, solver

    def _verdict(self, qp: QP) -> np.ndarray:
        """An answer that does not hold after the whole budget was spent is unfinished,
        not a verdict: no second solve."""
        if time.perf_counter() - self._started >= 0.9 * self.budget:
            raise OverBudgetError(f"qpOASES stopped at its time budget ({self.budget * 1e3:.2f} ms)")
        return super()._verdict(qp)

    def _solve(self, qp: QP, fresh: bool) -> np.ndarray:
        self._started = time.perf_counter()
        return super()._solve(qp, fresh)
