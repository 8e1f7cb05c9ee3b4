"""A controller exported as a standalone C library (:func:`export`), for loops that run
without Python: see :mod:`qpik.standalone.library`."""

from qpik.standalone.library import export, owner_names

__all__ = ["export", "owner_names"]
