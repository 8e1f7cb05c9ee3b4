"""DAQP (dual active set) with a persistent ``daqp.Model``: the active set carries over."""

from __future__ import annotations

import daqp
import numpy as np

from qpik.solvers.base import QP, BackendError, QPSolver

_EQUALITY = 5  # DAQP's sense flags: ACTIVE | IMMUTABLE
_INFINITE = 1e30  # DAQP's own infinity: bounds beyond it are ignored
_STATUS = {
    1: "optimal",
    2: "soft optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "nonconvex",
    -6: "overdetermined initial active set",
}


def _status(exitflag: int) -> str:
    return _STATUS.get(exitflag) or f"exit flag {exitflag}"


class DaqpSolver(QPSolver):
    """DAQP backend (the default). Bounds go in as DAQP's simple bounds, then the
    inequality rows, then the equality rows (sense ``ACTIVE | IMMUTABLE``). With rows,
    infinite bounds become DAQP's own infinity (1e30): a row that was active at the last
    solve and has since been switched off (a collision pair out of range) would otherwise
    reach the warm-started active set with an infinite bound and give NaN."""

    name = "daqp"

    def __init__(self) -> None:
        super().__init__()
        self._model: daqp.Model | None = None
        self._rows: np.ndarray | None = None

    def reset(self) -> None:
        super().reset()
        self._model = None

    def _solve(self, qp: QP, fresh: bool) -> np.ndarray:
        n, r, e = qp.sizes
        if r + e:  # DAQP takes one stack: simple bounds, inequality rows, equality rows
            if fresh:
                self._rows = np.empty((r + e, n)) if r and e else None
                self._upper, self._lower = np.empty(n + r + e), np.empty(n + r + e)
            if self._rows is None:  # one kind of rows: no copy
                rows = qp.C if r else qp.A
            else:
                rows = self._rows
                rows[:r], rows[r:] = qp.C, qp.A
            upper, lower = self._upper, self._lower
            upper[:n], lower[:n] = qp.ub, qp.lb
            if r:  # a row active at the last solve must not come back with an infinite bound
                np.minimum(qp.u, _INFINITE, out=upper[n : n + r])
                np.maximum(qp.l, -_INFINITE, out=lower[n : n + r])
            if e:
                upper[n + r :], lower[n + r :] = qp.b, qp.b
        else:  # bounds only: no copy
            rows, upper, lower = qp.C, qp.ub, qp.lb
        if fresh:
            sense = np.zeros(n + r + e, dtype=np.int32)
            sense[n + r :] = _EQUALITY
            model = daqp.Model()
            exitflag, _ = model.setup(qp.H, qp.g, rows, upper, lower, sense)
            if exitflag < 0:
                raise BackendError(f"setup: {_status(exitflag)}", infeasible=exitflag == -1)
            self._model = model
        else:
            assert self._model is not None
            exitflag = self._model.update(
                H=qp.H, f=qp.g, A=rows if r + e else None, bupper=upper, blower=lower
            )
            if exitflag < 0:
                raise BackendError(f"update: {_status(exitflag)}")
        x, _, exitflag, info = self._model.solve()
        self.status = _status(exitflag)
        self.iterations = info["iterations"]
        self.solve_time = info["solve_time"]
        if exitflag < 1:
            raise BackendError(self.status, infeasible=exitflag == -1)
        return x
