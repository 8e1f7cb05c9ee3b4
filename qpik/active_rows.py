r"""The general rows a QP actually needs: those with a finite bound, packed.

A problem with many rows that are mostly switched off (collision pieces beyond the
influence distance have :math:`l = -\infty`, :math:`u = +\infty`) would hand every
backend hundreds of rows it can only ignore, and the backends' cost grows with the
row count whether a row binds or not. :class:`ActiveRows` copies, after each
compiled call, the rows with a finite bound into a packed buffer of ``capacity``
rows (the rest of it switched off), which the QPs read. The capacity only grows,
in powers of two, so the backends see a new size rarely. ``limit`` bounds how many
of the ``limited`` rows (a constraint's with ``ConstraintRows.limit``) are packed:
when more are active, those with the highest lower bounds (for collision rows: the
closest pairs) are kept; the other rows are always packed.

The packing is one small C function (compiled and cached like the problems, called
through ctypes with a single pointer to its arguments: ~0.7 µs for 231 rows here, where
the same in numpy calls takes ~13 µs); without a compiler, or with a limit, numpy does
it.
"""

from __future__ import annotations

import ctypes

import numpy as np

from qpik.compiled import shared_library

SPARSE = 32  # problems with more general rows than this pack them

_SOURCE = r"""
#include <math.h>
typedef struct {
  long rows, n;
  const double *C, *l, *u;
  double *Cp, *lp, *up;
  long* index;
  long capacity;
} qpik_pack;

/* Copy the rows of (C, l, u) with a finite bound into (Cp, lp, up), in order, at most
   `capacity` of them, and their indices into `index`; switch the rest of the packed
   buffer off. Returns how many rows are active (more than `capacity`: grow, repeat). */
long qpik_pack_rows(const qpik_pack* p) {
  const long rows = p->rows, n = p->n, capacity = p->capacity;
  const double *C = p->C, *l = p->l, *u = p->u;
  double *Cp = p->Cp, *lp = p->lp, *up = p->up;
  long* index = p->index;
  long m = 0;
  for (long i = 0; i < rows; ++i) {
    if (l[i] > -INFINITY || u[i] < INFINITY) {
      if (m < capacity) {
        for (long j = 0; j < n; ++j) Cp[m * n + j] = C[i * n + j];
        lp[m] = l[i];
        up[m] = u[i];
        index[m] = i;
      }
      ++m;
    }
  }
  for (long k = m; k < capacity; ++k) {
    for (long j = 0; j < n; ++j) Cp[k * n + j] = 0.0;
    lp[k] = -INFINITY;
    up[k] = INFINITY;
  }
  return m;
}
"""


class _Pack(ctypes.Structure):
    """The packer's arguments (``qpik_pack`` above)."""

    _fields_ = [
        ("rows", ctypes.c_long),
        ("n", ctypes.c_long),
        *((name, ctypes.c_void_p) for name in ("C", "l", "u", "Cp", "lp", "up", "index")),
        ("capacity", ctypes.c_long),
    ]


_PACK: ctypes._CFuncPtr | None = None  # type: ignore[name-defined]
_LOADED = False


def _packer() -> ctypes._CFuncPtr | None:  # type: ignore[name-defined]
    global _PACK, _LOADED
    if not _LOADED:
        _LOADED = True
        library = shared_library("qpik_pack_rows", _SOURCE)
        if library is not None:
            try:
                function = ctypes.PyDLL(str(library)).qpik_pack_rows  # a µs call: keeps the GIL
            except OSError:
                return None
            function.restype = ctypes.c_long
            function.argtypes = [ctypes.c_void_p]
            _PACK = function
    return _PACK


class ActiveRows:
    """Packs the active rows of ``C``, ``l``, ``u`` (the full buffers, rewritten in place
    by the compiled problem) into ``self.C``, ``self.l``, ``self.u``; ``index`` says which
    rows they are."""

    def __init__(
        self, C: np.ndarray, l: np.ndarray, u: np.ndarray, limited: np.ndarray, limit: int | None
    ) -> None:
        self._C, self._l, self._u = C, l, u
        self._limited = limited
        self.limit = int(limited.sum()) if limit is None else max(1, min(limit, int(limited.sum())))
        self._most = int((~limited).sum()) + self.limit
        self._pack = _packer() if limit is None else None
        self._active = np.zeros(l.size, dtype=bool)
        self._upper = np.zeros(l.size, dtype=bool)
        self._index = np.zeros(l.size, dtype=np.int64)
        self._allocate(min(8, self._most))

    def _allocate(self, capacity: int) -> None:
        n = self._C.shape[1]
        self.capacity = capacity
        self.C = np.zeros((capacity, n))
        self.l = np.full(capacity, -np.inf)
        self.u = np.full(capacity, np.inf)
        self._used = 0
        pointers = (a.ctypes.data for a in (self._C, self._l, self._u, self.C, self.l, self.u, self._index))
        self._arguments = _Pack(self._l.size, n, *pointers, capacity)
        self._address = ctypes.addressof(self._arguments)  # one argument: ctypes converts it fast

    @property
    def index(self) -> np.ndarray:
        """The rows of the full buffers now packed, in order."""
        return self._index[: self._used]

    def select(self) -> bool:
        """Pack the active rows; True when the buffers were reallocated (new sizes)."""
        if self._pack is not None:
            m = self._pack(self._address)
            if m <= self.capacity:
                self._used = m
                return False
            self._allocate(min(self._most, 1 << int(m - 1).bit_length()))
            self._used = self._pack(self._address)
            return True
        return self._select_numpy()

    def _select_numpy(self) -> bool:
        l, u, active = self._l, self._u, self._active
        np.greater(l, -np.inf, out=active)
        np.logical_or(active, np.less(u, np.inf, out=self._upper), out=active)
        index = np.flatnonzero(active)
        if index.size > self._most:
            limited = np.flatnonzero(active & self._limited)
            if limited.size > self.limit:  # the highest lower bounds win
                limited = limited[np.argpartition(-l[limited], self.limit - 1)[: self.limit]]
                index = np.sort(np.concatenate((np.flatnonzero(active & ~self._limited), limited)))
        grown = index.size > self.capacity
        if grown:
            self._allocate(min(self._most, 1 << int(index.size - 1).bit_length()))
        m = index.size
        np.take(self._C, index, axis=0, out=self.C[:m])
        np.take(l, index, out=self.l[:m])
        np.take(u, index, out=self.u[:m])
        if m < self._used:  # switch off what the last selection used beyond m
            self.C[m : self._used] = 0.0
            self.l[m : self._used], self.u[m : self._used] = -np.inf, np.inf
        self._index[:m] = index
        self._used = m
        return grown
