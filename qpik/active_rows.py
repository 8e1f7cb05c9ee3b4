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

The packing is one small C function (``native/active_rows.c``, compiled and cached like
the problems, per row count, and loaded as a CasADi function, so that a step calls it
the way it calls the compiled problem: a small fraction of what the same in numpy calls
costs, and less than through ctypes when other code runs between steps); without a
compiler, or with a limit, numpy does it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import casadi as ca
import numpy as np

from qpik.compiled import C_TYPES, CompiledFunction, c_interface, external, native_source, shared_library

SPARSE = 32  # problems with more general rows than this pack them


@functools.cache
def _packer(rows: int, n: int, most: int) -> ca.Function | None:
    """The packing function for ``rows`` rows of ``n`` values (at most ``most`` packed),
    or None when nothing compiles here."""
    name = f"qpik_pack_{rows}_{n}_{most}"
    interface = c_interface(
        name,
        [("C", rows * n, 1), ("l", rows, 1), ("u", rows, 1), ("capacity", 1, 1)],
        [("Cp", most * n, 1), ("lp", most, 1), ("up", most, 1), ("index", most, 1), ("count", 1, 1)],
    )
    defines = (
        f"#define ROWS {rows}\n#define N {n}\n#define QPIK_PACK {name}\n#define QPIK_PACK_WORK {name}_work\n"
    )
    source = C_TYPES + defines + native_source("qpik", "active_rows.c") + interface
    library = shared_library(name, source)
    if library is None:
        return None
    try:
        return external(name, library, source)
    except RuntimeError:
        return None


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
        n = C.shape[1]
        self._Cp = np.zeros((self._most, n))
        self._lp, self._up = np.full(self._most, -np.inf), np.full(self._most, np.inf)
        self._index = np.zeros(self._most)  # (doubles: the packer's output)
        self._active = np.zeros(l.size, dtype=bool)
        self._upper = np.zeros(l.size, dtype=bool)
        self._capacity = np.zeros(1)
        packer = _packer(l.size, n, self._most) if limit is None else None
        self.packed: CompiledFunction | None = None  # holds the buffers `pack` runs on
        # the compiled packing (None: numpy packs) and the active row count it reports
        self.pack: Callable[[], None] | None = None
        self.count = np.zeros(1)
        if packer is not None:
            inputs: list[np.ndarray | None] = [C.reshape(-1), l, u, self._capacity]
            outputs = [self._Cp.reshape(-1), self._lp, self._up, self._index, self.count]
            self.packed = CompiledFunction(packer, inputs=inputs, outputs=outputs, native=lambda: packer)
            self.pack = self.packed.trigger
        self._used = 0
        self._allocate(min(8, self._most))

    def _allocate(self, capacity: int) -> None:
        """The QPs' rows become the first ``capacity`` of the packed buffers."""
        self.capacity = capacity
        self._capacity[0] = capacity
        self.C, self.l, self.u = self._Cp[:capacity], self._lp[:capacity], self._up[:capacity]

    @property
    def index(self) -> np.ndarray:
        """The rows of the full buffers now packed, in order."""
        used = self._used if self.pack is None else min(int(self.count[0]), self.capacity)
        return self._index[:used].astype(np.int64)

    def select(self) -> bool:
        """Pack the active rows; True when the QPs' buffers changed size."""
        if self.pack is not None:
            self.pack()
            return self.settle()
        return self._select_numpy()

    def settle(self) -> bool:
        """After the compiled packing: when more rows were active than the buffers hold,
        grow them and pack again (True: the QPs' buffers changed size)."""
        assert self.pack is not None
        m = int(self.count[0])
        if m <= self.capacity:
            return False
        self._allocate(min(self._most, 1 << (m - 1).bit_length()))
        self.pack()
        return True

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


def row_range(C: np.ndarray, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The least and the most of each row c·x over the box low ≤ x ≤ high (rows on the last axis)."""
    with np.errstate(invalid="ignore"):
        a, b = C * low, C * high
    a, b = np.where(C == 0.0, 0.0, a), np.where(C == 0.0, 0.0, b)
    return np.minimum(a, b).sum(axis=-1), np.maximum(a, b).sum(axis=-1)
