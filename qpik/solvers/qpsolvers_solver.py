"""Any backend of the qpsolvers package, as ``"qpsolvers:<name>"`` (no persistent workspace)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sp

from qpik.exceptions import InvalidInputError
from qpik.solvers.base import QP, BackendError, QPSolver

# tolerances tighter than the backends' defaults, so that every backend agrees to ~1e-6
_TIGHT: dict[str, dict[str, Any]] = {
    "clarabel": {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 100000, "polishing": False},
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0},
}


class QpsolversSolver(QPSolver):
    r"""Through ``qpsolvers.solve_problem``: the equality rows become :math:`A x = b`, the
    inequality rows :math:`G x \le h` (finite sides only). ``options`` go to the backend
    (defaults: tight tolerances where it has them)."""

    def __init__(self, backend: str, **options: Any) -> None:
        super().__init__()
        if backend not in qpsolvers.available_solvers:
            raise InvalidInputError(
                f"qpsolvers backend {backend!r} is not installed; available: "
                f"{', '.join(qpsolvers.available_solvers)}"
            )
        self.backend = backend
        self.name = f"qpsolvers:{backend}"
        self._sparse = backend in qpsolvers.sparse_solvers and backend not in qpsolvers.dense_solvers
        self.options = {**_TIGHT.get(backend, {}), **options}

    def _solve(self, qp: QP, fresh: bool) -> np.ndarray:
        upper, lower = np.isfinite(qp.u), np.isfinite(qp.l)
        G = np.vstack((qp.C[upper], -qp.C[lower]))
        h = np.concatenate((qp.u[upper], -qp.l[lower]))
        convert = sp.csc_matrix if self._sparse else np.asarray
        equal = qp.b.size > 0
        problem = qpsolvers.Problem(
            convert(qp.H),
            qp.g,
            convert(G) if h.size else None,
            h if h.size else None,
            convert(qp.A) if equal else None,
            qp.b if equal else None,
            qp.lb,
            qp.ub,
        )
        start = time.perf_counter()
        solution = qpsolvers.solve_problem(problem, solver=self.backend, **self.options)
        self.solve_time = time.perf_counter() - start
        self.iterations = int(getattr(solution.extras.get("info", None), "iter", 0) or 0)
        if not solution.found or solution.x is None:
            self.status = "not found"
            raise BackendError(self.status)
        self.status = "optimal"
        return np.asarray(solution.x, dtype=float)

    def __repr__(self) -> str:
        return f"QpsolversSolver({self.backend!r})"
