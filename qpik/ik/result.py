"""What an IK solve returns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class IKResult:
    """The outcome of :func:`qpik.solve_ik`: ``q`` (within the joint limits; the best found
    when ``success`` is False), ``iterations`` over all attempts, ``restarts`` (attempts
    after the first), the final ``position_error`` (m) and ``orientation_error`` (rad, 0
    with ``position_only``), the wall ``time`` (s) and the ``method``."""

    q: np.ndarray
    success: bool
    iterations: int
    restarts: int
    position_error: float
    orientation_error: float
    time: float
    method: str
