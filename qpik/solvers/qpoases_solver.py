"""qpOASES (online active set, through CasADi's ``conic``) with hot starts.

qpOASES keeps its active set and factorisations from one solve to the next and
"hot-starts" from them (Ferreau et al.), which pays on sequences of similar QPs such
as the MPC's. CasADi ships it, so this backend needs nothing beyond casadi. The
QP's arrays are written into buffers bound to the solver once (no conversion per
call); a result that breaks its bounds or rows by more than :data:`_TOL` is checked
again through an ordinary call, for qpOASES's own verdict.
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import casadi as ca
import numpy as np

from qpik.solvers.base import QP, BackendError, QPSolver

_TOL = 1e-6  # largest violation of a bound or row accepted from a solve
_INFINITE = 1e20  # qpOASES's infinity: bounds beyond it are dropped
_libc = ctypes.CDLL(None)
_OPTIONS: dict[str, Any] = {
    "printLevel": "none",
    "sparse": False,
    "hessian_type": "posdef",
    "error_on_fail": False,
    # the first solve starts with every bound inactive, as most are in a control step; from
    # qpOASES's default (all at their lower side) its homotopy left 1.6e-5 rad/s along a
    # redundant arm's flat nullspace where the minimiser is 0
    "initialStatusBounds": "inactive",
}


@contextmanager
def _quiet() -> Iterator[None]:
    """Standard output silenced at the file-descriptor level: qpOASES prints its banner
    from C++ when a solver's memory is first created."""
    sys.stdout.flush()
    _libc.fflush(None)
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
            _libc.fflush(None)  # what C++ buffered goes to /dev/null too
    finally:
        os.dup2(saved, 1)
        os.close(saved)


class QpoasesSolver(QPSolver):
    """qpOASES backend: one dense ``SQProblem`` per size, hot-started every solve. The
    inequality and equality rows go in as one stack (equalities with l = u)."""

    name = "qpoases"

    def __init__(self) -> None:
        super().__init__()
        self._solver: ca.Function | None = None

    def reset(self) -> None:
        super().reset()
        self._solver = None

    def _setup(self, n: int, m: int) -> None:
        with _quiet():
            solver = ca.conic(
                "qpoases", "qpoases", {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)}, _OPTIONS
            )
            buffer, self._trigger = solver.buffer()
        self._in = {solver.name_in(i): np.zeros(solver.nnz_in(i)) for i in range(solver.n_in())}
        self._out = {solver.name_out(i): np.zeros(solver.nnz_out(i)) for i in range(solver.n_out())}
        for i, array in enumerate(self._in.values()):
            buffer.set_arg(i, memoryview(array))  # type: ignore[call-arg, arg-type]
        for i, array in enumerate(self._out.values()):
            buffer.set_res(i, memoryview(array))  # type: ignore[call-arg, arg-type]
        self._buffer, self._solver = buffer, solver

    def _solve(self, qp: QP, fresh: bool) -> np.ndarray:
        n, r, e = qp.sizes
        if fresh or self._solver is None:
            self._setup(n, r + e)
        data = self._in
        data["h"][...] = qp.H.reshape(-1)
        data["g"][...] = qp.g
        rows = data["a"].reshape(n, r + e)  # column-major rows × n: the rows transposed
        rows[:, :r], rows[:, r:] = qp.C.T, qp.A.T
        np.maximum(qp.lb, -_INFINITE, out=data["lbx"])
        np.minimum(qp.ub, _INFINITE, out=data["ubx"])
        np.maximum(qp.l, -_INFINITE, out=data["lba"][:r])
        np.minimum(qp.u, _INFINITE, out=data["uba"][:r])
        data["lba"][r:], data["uba"][r:] = qp.b, qp.b
        with _quiet():  # qpOASES prints its verdicts on infeasible problems whatever printLevel says
            self._trigger()
        x = self._out["x"].copy()
        if not self._holds(qp, x):
            x = self._verdict(qp)
        self.status = "optimal"  # the buffered call reports no statistics
        return x

    def _holds(self, qp: QP, x: np.ndarray) -> bool:
        """Whether x is finite and within :data:`_TOL` of every bound and row."""
        if not np.all(np.isfinite(x)):
            return False
        over = max(float(np.max(qp.lb - x, initial=0.0)), float(np.max(x - qp.ub, initial=0.0)))
        if qp.l.size:
            Cx = qp.C @ x
            over = max(over, float(np.max(qp.l - Cx)), float(np.max(Cx - qp.u)))
        if qp.b.size:
            over = max(over, float(np.max(np.abs(qp.A @ x - qp.b))))
        return over <= _TOL

    def _verdict(self, qp: QP) -> np.ndarray:
        """The same data solved through an ordinary call, which reports qpOASES's status:
        its solution if that holds, else a BackendError with the status."""
        assert self._solver is not None
        n, m = qp.g.size, self._in["lba"].size
        data: dict[str, np.ndarray] = {k: self._in[k] for k in ("g", "lbx", "ubx", "lba", "uba")}
        data["h"], data["a"] = self._in["h"].reshape(n, n), self._in["a"].reshape(n, m).T
        with _quiet():  # an ordinary call creates a memory of its own
            x = np.array(self._solver(**data)["x"]).reshape(-1)
        stats = self._solver.stats()
        status = str(stats.get("return_status", "failed"))
        if stats.get("success") and self._holds(qp, x):
            return x
        raise BackendError(status, infeasible="infeasib" in status.lower())
