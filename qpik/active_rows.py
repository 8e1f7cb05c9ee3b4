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
"""

from __future__ import annotations

import numpy as np

SPARSE = 32  # problems with more general rows than this pack them


class ActiveRows:
    """Packs the active rows of ``C``, ``l``, ``u`` (the full buffers, rewritten in place
    by the compiled problem) into ``self.C``, ``self.l``, ``self.u``."""

    def __init__(
        self, C: np.ndarray, l: np.ndarray, u: np.ndarray, limited: np.ndarray, limit: int | None
    ) -> None:
        self._C, self._l, self._u = C, l, u
        self._limited = limited
        self.limit = int(limited.sum()) if limit is None else max(1, min(limit, int(limited.sum())))
        self._most = int((~limited).sum()) + self.limit
        self.index = np.zeros(0, dtype=np.intp)  # rows of the full buffers now packed
        self._active = np.zeros(l.size, dtype=bool)
        self._upper = np.zeros(l.size, dtype=bool)
        self._allocate(min(8, self._most))

    def _allocate(self, capacity: int) -> None:
        n = self._C.shape[1]
        self.capacity = capacity
        self.C = np.zeros((capacity, n))
        self.l = np.full(capacity, -np.inf)
        self.u = np.full(capacity, np.inf)
        self._used = 0

    def select(self) -> bool:
        """Pack the active rows; True when the buffers were reallocated (new sizes)."""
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
        self._used = m
        self.index = index
        return grown
