"""Any backend of the qpsolvers package, as ``"qpsolvers:<name>"`` (no persistent workspace)."""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sp

from qpik.exceptions import InvalidInputError
from qpik.solvers.base import QP, BackendError, QPSolver
from qpik.solvers.polish import polish

# tolerances tighter than the backends' defaults, so that every backend agrees to ~1e-6
_TIGHT: dict[str, dict[str, Any]] = {
    "clarabel": {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 100000, "polishing": False},
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0},
}


_PINNED = 1e-10  # rad/s: a box narrower than this is a point
# relative widening of the inequalities next to equality rows (a lower priority level, whose
# frozen rows fix some joints at a bound up to rounding); the controller projects the answer
# back onto the exact bounds
_SLACK = 1e-10


class QpsolversSolver(QPSolver):
    r"""Through ``qpsolvers.solve_problem``: the equality rows and the joints whose bounds are
    a point become :math:`A x = b`; the inequality rows and the other bounds
    :math:`G x \le h` (finite sides only). ``options`` go to the backend
    (defaults: tight tolerances where it has them). The backend's answer is then polished
    to the exact minimiser of its active set (:mod:`qpik.solvers.polish`), so that every
    backend gives the same q̇ where the cost is flat, and an "almost solved" verdict whose
    active set is right counts as solved."""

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
        # bounds become rows here: a joint pinned to a point (braking at a limit: lb = ub, or
        # within rounding) is an equality, which quadprog cannot take as two inequalities
        n = qp.g.size
        identity = np.eye(n)
        pinned = qp.ub - qp.lb <= _PINNED
        upper, lower = ~pinned & np.isfinite(qp.ub), ~pinned & np.isfinite(qp.lb)
        G = np.vstack((qp.C[np.isfinite(qp.u)], -qp.C[np.isfinite(qp.l)], identity[upper], -identity[lower]))
        h = np.concatenate((qp.u[np.isfinite(qp.u)], -qp.l[np.isfinite(qp.l)], qp.ub[upper], -qp.lb[lower]))
        if qp.b.size:  # frozen rows: rounding must not make them clash with an active bound
            h = h + _SLACK * (1.0 + np.abs(h))
        A = np.vstack((qp.A, identity[pinned]))
        b = np.concatenate((qp.b, qp.lb[pinned]))
        convert = sp.csc_matrix if self._sparse else np.asarray
        problem = qpsolvers.Problem(
            convert(qp.H),
            qp.g,
            convert(G) if h.size else None,
            h if h.size else None,
            convert(A) if b.size else None,
            b if b.size else None,
        )
        start = time.perf_counter()
        with warnings.catch_warnings():  # a backend's warning about its verdict: the verdict is enough
            warnings.simplefilter("ignore")
            solution = qpsolvers.solve_problem(problem, solver=self.backend, **self.options)
        self.solve_time = time.perf_counter() - start
        self.iterations = int(getattr(solution.extras.get("info", None), "iter", 0) or 0)
        x = None if solution.x is None else np.asarray(solution.x, dtype=float)
        exact = None if x is None or not np.all(np.isfinite(x)) else polish(qp.H, qp.g, G, h, A, b, x)
        if exact is not None:
            self.status = "optimal" if solution.found else "optimal (polished)"
            return exact
        if not solution.found or x is None:
            self.status = "not found"
            raise BackendError(self.status)
        self.status = "optimal"
        return x

    def __repr__(self) -> str:
        return f"QpsolversSolver({self.backend!r})"
