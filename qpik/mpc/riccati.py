r"""A structure-exploiting solver for the horizon when only box bounds remain: projected
Newton with a Riccati recursion, in C.

The horizon's QP is a linear-quadratic control problem,

.. math::
   \min_{w}\ \sum_{k=0}^{N-1} \tfrac12 z_{k+1}^T Q_k z_{k+1} + q_k^T z_{k+1}
            + \tfrac12 w_k^T R_k w_k + r_k^T w_k
   \quad\text{s.t.}\quad z_{k+1} = A z_k + B w_k,\ \ lo_k \le w_k \le hi_k,

with z_0 given. When every other row of the horizon is implied by these bounds (see
:meth:`qpik.mpc.condensed.CondensedQP.implied`), solving this is solving the whole QP,
in :math:`O(N)` instead of the dense QP's :math:`O(N^3)`.

The method is Bertsekas' projected Newton for box constraints: at the current w, the
gradient (one backward adjoint pass) splits the inputs into those held at a bound (at
it, and pushed outward) and the free ones; the minimiser over the free inputs, the
held ones fixed, is one Riccati recursion (backward: the free inputs' feedback
:math:`w_F = K z + \kappa` from a Cholesky factor of :math:`H_{FF}`, :math:`H = R + B^T P B`;
forward: the rollout); a projected line search (Armijo) takes the step. It stops when
the projected gradient vanishes (to ``tol``): the working set is then optimal and the
point the exact minimiser on it. Warm-started from the last plan, it needs a few
iterations; each costs :math:`O(N (n_z^3 + n_u^3))`.

The C is ``native/riccati.c``. It returns the iteration count, -1 when it did not
converge within ``max_iter``, or -4 when more than a share ``crowded`` of the warm
start's inputs sit at a bound (with many bounds changing at once, an active-set method
on the dense QP gets there in fewer, cheaper steps); the caller then solves the dense QP.
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np

from qpik.compiled import loaded_library, native_source


@functools.cache
def _library() -> ctypes.CDLL | None:
    loaded = loaded_library("qpik_box_lq", native_source("qpik.mpc", "riccati.c"))
    if loaded is None:
        return None
    loaded.qpik_box_lq.restype = ctypes.c_long
    integer, real, pointer = ctypes.c_int, ctypes.c_double, ctypes.c_void_p
    loaded.qpik_box_lq.argtypes = (integer,) * 3 + (pointer,) * 12 + (integer, real, real)
    loaded.qpik_box_implied.restype = ctypes.c_int
    loaded.qpik_box_implied.argtypes = (integer, integer, real, integer) + (pointer,) * 7
    return loaded


class BoxLQ:
    """Buffers for one horizon's box-bounded LQ problem (module docstring) and the call.
    Fill ``Q`` (N, nz, nz), ``q`` (N, nz), ``R`` (N, nu, nu), ``r`` (N, nu), ``z0``, ``lo``,
    ``hi`` (N, nu) and the warm start ``w``; :meth:`solve` overwrites ``w``, the states
    ``z`` (N+1, nz) and ``cost``. ``available`` is False without a C compiler."""

    def __init__(
        self,
        N: int,
        A: np.ndarray,
        B: np.ndarray,
        max_iterations: int = 10,
        tol: float = 1e-7,
        crowded: float = 0.3,
    ) -> None:
        nz, nu = B.shape
        self.N, self.nz, self.nu = N, nz, nu
        self.A, self.B = np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(B, dtype=float)
        self.Q, self.q = np.zeros((N, nz, nz)), np.zeros((N, nz))
        self.R, self.r = np.zeros((N, nu, nu)), np.zeros((N, nu))
        self.z0, self.lo, self.hi = np.zeros(nz), np.zeros((N, nu)), np.zeros((N, nu))
        self.w, self.z, self._cost = np.zeros((N, nu)), np.zeros((N + 1, nz)), np.zeros(1)
        self.max_iterations, self.tol, self.crowded = max_iterations, tol, crowded
        self.library = _library()
        arrays = (
            self.A,
            self.B,
            self.Q,
            self.q,
            self.R,
            self.r,
            self.z0,
            self.lo,
            self.hi,
            self.w,
            self.z,
            self._cost,
        )
        self._pointers = [a.ctypes.data for a in arrays]
        self.iterations = 0

    @property
    def available(self) -> bool:
        return self.library is not None

    @property
    def cost(self) -> float:
        """The LQ objective at the last solution."""
        return float(self._cost[0])

    def solve(self) -> bool:
        """Solve in place; False when the warm start has more than ``crowded`` of its
        inputs at a bound, or the method did not converge (or is unavailable)."""
        if self.library is None:
            return False
        result = self.library.qpik_box_lq(
            self.N, self.nz, self.nu, *self._pointers, self.max_iterations, self.tol, self.crowded
        )
        self.iterations = int(result)
        return result >= 0
