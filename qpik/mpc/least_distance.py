r"""The condensed QP as a least-distance problem, for a dual active-set backend.

With the Cholesky factor :math:`H = L L^T`, :math:`T = L^{-T}` and :math:`y = L^T U`,

.. math::
   \tfrac12 U^T H U + g^T U = \tfrac12\|y\|^2 + (T^T g)^T y,\qquad
   lb \le T y \le ub,\quad l \le C T y \le u,

so every bound and row on U is a row on y and the Hessian is the identity. DAQP forms
this problem itself from any QP before it iterates (the factor, its inverse and the
product with every row: ~4.7 million multiply-adds for the Panda's horizon of 20 stages,
140 inputs and 387 rows), in loops that a time budget cannot interrupt. Formed here, it
costs the factor and its inverse (one C call, :file:`native/least_distance.c`, ~1.4
million), the rows' structure does the rest (:meth:`CondensedQP.times
<qpik.mpc.condensed.CondensedQP.times>`: running sums and differences of T's rows), and
the other rows (collision pairs, bound pieces: few inputs each) are products in C that
skip their zeros. No BLAS: on a shared machine a threaded BLAS made the factor of 140
inputs take a median 3.7 ms and a p90 of 182 ms, against 0.07 ms on one thread.
Handed the formed problem, DAQP sees a diagonal Hessian and copies the rows, only those
that can bind (:meth:`LeastDistanceQP.write`; on the Panda's hostile run 302 of 527 on
average). Its iterations are those of the condensed QP, and so is the working set it
carries from solve to solve: the rows that are always there keep their places.
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np

from qpik.compiled import loaded_library, native_source
from qpik.exceptions import SolverError
from qpik.mpc.condensed import CondensedQP
from qpik.solvers.base import QP, QPSolver

_FAR = 1e30  # DAQP's infinity: y's own bounds, which do not exist


@functools.cache
def _library() -> ctypes.CDLL | None:
    loaded = loaded_library("qpik_ldp", native_source("qpik.mpc", "least_distance.c"))
    if loaded is None:
        return None
    loaded.qpik_ldp_factor.restype = ctypes.c_int
    loaded.qpik_ldp_factor.argtypes = (ctypes.c_int,) + (ctypes.c_void_p,) * 3
    loaded.qpik_ldp_times.restype = None
    loaded.qpik_ldp_times.argtypes = (ctypes.c_int,) * 2 + (ctypes.c_void_p,) * 3
    loaded.qpik_ldp_inputs.restype = None
    loaded.qpik_ldp_inputs.argtypes = (ctypes.c_int,) + (ctypes.c_void_p,) * 3
    return loaded


class LeastDistanceQP:
    """The least-distance form (module docstring) of a condensed QP, written in place by
    its owner: :meth:`write` forms it, :meth:`inputs` maps its solution back. None from
    :meth:`of` without a C compiler (the backend then forms it itself)."""

    def __init__(self, condensed: CondensedQP, first: int, library: ctypes.CDLL) -> None:
        source = condensed.qp
        n, r, _ = source.sizes
        self.condensed, self.source = condensed, source
        self.qp = QP(
            H=np.eye(n),
            g=np.zeros(n),
            lb=np.full(n, -_FAR),
            ub=np.full(n, _FAR),
            C=np.zeros((n + r, n)),
            l=np.zeros(n + r),
            u=np.zeros(n + r),
            A=np.zeros((0, n)),
            b=np.zeros(0),
        )
        self._factor = np.zeros((n, n))
        self._product = np.zeros((r, n))  # C T, every row
        positions, extra = condensed.position_rows, condensed.extra
        # kept on every solve, in this order: rate changes, stopping room, the first stage's rows
        self._kept = np.arange(positions.stop, extra.start + first)
        self._positions = np.arange(positions.start, positions.stop)
        self._predicted = extra.start + first  # the predicted stages' rows: those written
        self.T = self.qp.C[:n]  # L^{-T}, the bounds' rows: U = T y
        self._call = functools.partial(
            library.qpik_ldp_factor, n, source.H.ctypes.data, self._factor.ctypes.data, self.T.ctypes.data
        )
        self._times, self._inputs = library.qpik_ldp_times, library.qpik_ldp_inputs
        self._own = condensed.extra.start  # the condensed QP's own rows, before those left to others
        self._rows, self._products = np.zeros((r - self._own, n)), np.zeros((r - self._own, n))

    @classmethod
    def of(cls, condensed: CondensedQP, first: int) -> LeastDistanceQP | None:
        """The form of ``condensed``, whose rows left to others begin with ``first`` rows
        of the first stage; None without a C compiler."""
        library = _library()
        return None if library is None else cls(condensed, first, library)

    def write(self) -> int:
        """Form the problem from the source's current values; how many of its rows are in
        use (the first ones; the others are left at ±inf). Rows that no U within the
        bounds and the rate-change rows can break are left out
        (:meth:`CondensedQP.needed_positions <qpik.mpc.condensed.CondensedQP.needed_positions>`),
        as are the predicted stages' unwritten rows: the rate changes, stopping rows and
        the first stage's rows keep their places from solve to solve, and with them DAQP's
        working set."""
        source, qp, n = self.source, self.qp, self.source.g.size
        if self._call() != 0:
            raise SolverError("the condensed Hessian is not positive definite")
        self.condensed.times(self.T, self._product[: self._own])
        others = self._own + np.flatnonzero(np.any(source.C[self._own :], axis=1))  # those written
        count = others.size
        np.take(source.C, others, axis=0, out=self._rows[:count])
        self._times(count, n, self._rows.ctypes.data, self.T.ctypes.data, self._products.ctypes.data)
        self._product[self._own :] = 0.0
        self._product[others] = self._products[:count]
        written = others[others >= self._predicted]
        rows = np.concatenate([self._kept, self._positions[self.condensed.needed_positions()], written])
        count = n + rows.size
        np.take(self._product, rows, axis=0, out=qp.C[n:count])
        np.take(source.l, rows, out=qp.l[n:count])
        np.take(source.u, rows, out=qp.u[n:count])
        qp.l[count:], qp.u[count:] = -np.inf, np.inf
        qp.l[:n], qp.u[:n] = source.lb, source.ub
        self._times(1, n, source.g.ctypes.data, self.T.ctypes.data, qp.g.ctypes.data)  # gᵀ T
        return count

    def set_up(self, solver: QPSolver) -> None:
        """Give ``solver`` its workspace for this problem now, on a problem with no rows in
        use (its Hessian is always the identity), so that the first step's QP is an
        update, as every later one is."""
        self.qp.l[...], self.qp.u[...] = -np.inf, np.inf
        self.qp.g[...] = 0.0
        solver.use_rows(0)
        solver.solve(self.qp)

    def inputs(self, y: np.ndarray) -> np.ndarray:
        """The source's variables for the solution y."""
        y = np.ascontiguousarray(y, dtype=np.float64)
        x = np.empty_like(y)
        self._inputs(y.size, self.T.ctypes.data, y.ctypes.data, x.ctypes.data)
        return x
