"""Unimation PUMA 560, standard DH."""

from __future__ import annotations

import math

from qpik.dh import DHRow
from qpik.robot import Robot

_DEG = math.pi / 180.0
# a (m), alpha (rad), d (m), joint range (deg)
_TABLE = (
    (0.0, math.pi / 2, 0.0, (-160.0, 160.0)),
    (0.4318, 0.0, 0.0, (-45.0, 225.0)),
    (0.0203, -math.pi / 2, 0.15005, (-225.0, 45.0)),
    (0.0, math.pi / 2, 0.4318, (-110.0, 170.0)),
    (0.0, -math.pi / 2, 0.0, (-100.0, 100.0)),
    (0.0, 0.0, 0.0, (-266.0, 266.0)),
)
_V_MAX = 1.0  # rad/s: an assumption, see the docstring


def puma560() -> Robot:
    r"""The PUMA 560 with the standard DH parameters and joint ranges of P. Corke,
    "A Robotics Toolbox for MATLAB", IEEE Robotics & Automation Magazine 3(1), 1996.

    Joints 4–6 form a spherical wrist; its rotational Jacobian has determinant
    :math:`\pm\sin\theta_5` (the notes' §4.2), singular at :math:`\theta_5 = 0`. The
    sources give no per-joint rate limits, so ``v_max`` is an assumed 1 rad/s on every
    joint. ``q_neutral`` is the toolbox's nominal pose ``[0, π/4, -π, 0, π/4, 0]``.
    """
    rows = [
        DHRow(a=a, alpha=alpha, d=d, q_min=lo * _DEG, q_max=hi * _DEG, v_max=_V_MAX)
        for a, alpha, d, (lo, hi) in _TABLE
    ]
    return Robot.from_dh(rows, name="puma560", q_neutral=[0.0, math.pi / 4, -math.pi, 0.0, math.pi / 4, 0.0])
