"""Where an exported controller's buffers lie in its workspace.

The native step (:mod:`qpik.native_step`) reads and writes numpy buffers by address: the
compiled pieces' inputs and outputs, the bounds, the levels' matrices, its own scratch.
:class:`Memory` collects those address ranges, merges the ones that overlap (a stage's
rows are a block of the problem's), lays the merged ranges one after the other in one
array of doubles, and gives every address its offset there, and the data they hold now
(the parameters as set, the settings the problem was built with): an export's workspace
starts from that copy.
"""

from __future__ import annotations

import ctypes

import numpy as np

_DOUBLE = 8


class Memory:
    """Address ranges (:meth:`add`), then their offsets (:meth:`offset`) in one array."""

    def __init__(self) -> None:
        self._spans: list[tuple[int, int]] = []
        self._empty: set[int] = set()
        self._regions: list[tuple[int, int, int]] | None = None  # (start, end, offset)
        self.size = 0  # doubles

    def add(self, address: int | None, count: int) -> None:
        """``count`` doubles from ``address`` (None: nothing; 0 doubles: an empty buffer,
        at offset -1 unless it lies in another)."""
        if not address:
            return
        if count > 0:
            self._spans.append((address, address + count * _DOUBLE))
        else:
            self._empty.add(address)

    def _laid(self) -> list[tuple[int, int, int]]:
        if self._regions is None:
            regions: list[tuple[int, int, int]] = []
            for start, end in sorted(self._spans):
                if regions and start < regions[-1][1]:
                    first, last, _ = regions[-1]
                    regions[-1] = (first, max(last, end), 0)
                else:
                    regions.append((start, end, 0))
            offset = 0
            for i, (start, end, _) in enumerate(regions):
                if (start - regions[0][0]) % _DOUBLE:
                    raise ValueError("a buffer that is not aligned to a double")
                regions[i] = (start, end, offset)
                offset += (end - start) // _DOUBLE
            self._regions, self.size = regions, offset
        return self._regions

    def offset(self, address: int | None) -> int:
        """The offset (in doubles) of ``address`` in the array; -1 for None or 0."""
        if not address:
            return -1
        for start, end, offset in self._laid():
            if start <= address < end:
                return offset + (address - start) // _DOUBLE
        if address in self._empty:
            return -1
        raise KeyError(f"address {address:#x} is in no buffer added")

    def data(self) -> np.ndarray:
        """The doubles every range holds now, laid as :meth:`offset` says."""
        regions = self._laid()
        out = np.zeros(self.size)
        for start, end, offset in regions:
            raw = ctypes.string_at(start, end - start)
            out[offset : offset + (end - start) // _DOUBLE] = np.frombuffer(raw, dtype=np.float64)
        return out
