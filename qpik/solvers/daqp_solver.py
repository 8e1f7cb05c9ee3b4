"""DAQP (dual active set) with a persistent workspace: the active set carries over."""

from __future__ import annotations

from typing import Any

import daqp
import numpy as np

from qpik.solvers import daqp_native
from qpik.solvers.base import QP, BackendError, LimitReachedError, QPSolver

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
    -7: "time limit",
}
_STOPPED = (-4, -7)  # the exit flags of limit()


def _status(exitflag: int) -> str:
    return _STATUS.get(exitflag) or f"exit flag {exitflag}"


class _Figure:
    """One of a solve's figures (``iterations``, ``solve_time``): read from DAQP's result
    after a native solve (only when asked), else the value last set."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name, self.stored = name, f"_{name}"

    def __get__(self, solver: DaqpSolver | None, owner: type | None = None) -> Any:
        if solver is None:
            return self
        model = solver._model
        if isinstance(model, daqp_native.NativeDaqp):
            return getattr(model, self.name)
        return getattr(solver, self.stored)

    def __set__(self, solver: DaqpSolver, value: float) -> None:
        setattr(solver, self.stored, value)


class DaqpSolver(QPSolver):
    """DAQP backend (the default). Bounds go in as DAQP's simple bounds, then the
    inequality rows, then the equality rows (sense ``ACTIVE | IMMUTABLE``). With rows,
    infinite bounds become DAQP's own infinity (1e30): a row that was active at the last
    solve and has since been switched off (a collision pair out of range) would otherwise
    reach the warm-started active set with an infinite bound and give NaN.

    ``native`` (default: whenever it works here) drives DAQP through its C interface
    (:mod:`qpik.solvers.daqp_native`); otherwise, or with ``native=False``, through the
    ``daqp.Model`` wrapper. Both give the same iterates: the same C code solves."""

    name = "daqp"

    def __init__(self, native: bool | None = None) -> None:
        super().__init__()
        self.native = daqp_native.available() if native is None else bool(native)
        self._model: daqp.Model | daqp_native.NativeDaqp | None = None
        self._rows: np.ndarray | None = None
        self._limits: tuple[int, float] | None = None  # (iterations, seconds) of limit()
        self._rows_in_use: int | None = None  # of use_rows()

    def limit(self, iterations: int | None = None, seconds: float | None = None) -> bool:
        """DAQP stops after ``iterations`` or after ``seconds`` of its own solve (it looks
        at its clock every 32 iterations); None for no limit. A stopped solve raises
        :class:`~qpik.solvers.base.LimitReachedError` and DAQP's working set carries over."""
        self._limits = (10000 if iterations is None else max(1, int(iterations)), seconds or 0.0)
        return self._apply_limits()

    def use_rows(self, count: int | None = None) -> bool:
        """Later solves read the first ``count`` rows of C alone (None: all); whether they
        do (natively driven, without equality rows)."""
        self._rows_in_use = count
        model = self._model
        if isinstance(model, daqp_native.NativeDaqp) and model.qp is not None:
            return model.use_rows(model.qp.sizes[1] if count is None else count)
        return count is None or self.native

    def _apply_limits(self) -> bool:
        model, (iterations, seconds) = self._model, self._limits or (10000, 0.0)
        if isinstance(model, daqp_native.NativeDaqp):
            return model.limit(iterations, seconds)
        if isinstance(model, daqp.Model):
            model.settings = model.settings | {"iter_limit": iterations, "time_limit": seconds}
        return True

    def reset(self) -> None:
        super().reset()
        self._model = None

    def _solve(self, qp: QP, fresh: bool) -> np.ndarray:
        if not self.native:
            return self._solve_wrapped(qp, fresh)
        model = self._model
        if fresh:
            model = daqp_native.NativeDaqp(qp)
            if model.setup_flag < 0:
                raise BackendError(f"setup: {_status(model.setup_flag)}", infeasible=model.setup_flag == -1)
            self._model = model
            if self._limits is not None:
                self._apply_limits()
            if self._rows_in_use is not None and not model.use_rows(self._rows_in_use):
                raise BackendError(f"{self._rows_in_use} rows in use of {qp.sizes[1]}")
        assert isinstance(model, daqp_native.NativeDaqp)
        if qp is not model.qp:
            model.aim(qp)
        model.run()
        if model.flag[0] != 1.0:
            return self._result(model.x.copy(), int(model.flag[0]))
        self.status = "optimal"  # (every step's case: no more Python calls than these)
        return model.x.copy()

    def _solve_wrapped(self, qp: QP, fresh: bool) -> np.ndarray:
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
            sense[n + r :] = daqp_native.EQUALITY
            model = daqp.Model()
            exitflag, _ = model.setup(qp.H, qp.g, rows, upper, lower, sense)
            if exitflag < 0:
                raise BackendError(f"setup: {_status(exitflag)}", infeasible=exitflag == -1)
            self._model = model
            if self._limits is not None:
                self._apply_limits()
        else:
            assert isinstance(self._model, daqp.Model)
            exitflag = self._model.update(
                H=qp.H, f=qp.g, A=rows if r + e else None, bupper=upper, blower=lower
            )
            if exitflag < 0:
                raise BackendError(f"update: {_status(exitflag)}")
        assert isinstance(self._model, daqp.Model)
        x, _, exitflag, info = self._model.solve()
        self.iterations, self.solve_time = info["iterations"], info["solve_time"]
        return self._result(x, exitflag)

    iterations = _Figure()  # type: ignore[assignment]
    solve_time = _Figure()  # type: ignore[assignment]  # s, as DAQP measures it

    def _result(self, x: np.ndarray, exitflag: int) -> np.ndarray:
        self.status = _status(exitflag)
        if exitflag in _STOPPED and self._limits is not None:
            raise LimitReachedError(self.status)
        if exitflag < 1:
            raise BackendError(self.status, infeasible=exitflag == -1)
        return x
