"""What an IK solve returns."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class IKResult(NamedTuple):
    """The outcome of :func:`qpik.solve_ik`: ``q`` (within the joint limits; the best found
    when ``success`` is False), ``iterations`` over all attempts, ``restarts`` (attempts
    after the first), the final ``position_error`` (m) and ``orientation_error`` (rad, 0
    with ``position_only``), the wall ``time`` (s) and the ``method``. Immutable (a named
    tuple: a tenth of a frozen dataclass's construction time, which counted here)."""

    q: np.ndarray
    success: bool
    iterations: int
    restarts: int
    position_error: float
    orientation_error: float
    time: float
    method: str
