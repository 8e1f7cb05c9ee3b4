"""What an IK solve returns."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class IKResult(NamedTuple):
    """The outcome of :func:`qpik.solve_ik`. Immutable (a named tuple: a tenth of a frozen
    dataclass's construction time, which counted here).

    Attributes:
        q (numpy.ndarray): shape ``(n,)``, rad or m, within the joint limits; the best found
            when ``success`` is False.
        success (bool): both errors within the tolerance.
        iterations (int): over all attempts.
        restarts (int): the attempts after the first.
        position_error (float): the final position error, m.
        orientation_error (float): the final orientation error, rad (0 with ``position_only``).
        time (float): the wall time of the solve, s.
        method (str): the method that ran.
    """

    q: np.ndarray
    success: bool
    iterations: int
    restarts: int
    position_error: float
    orientation_error: float
    time: float
    method: str
