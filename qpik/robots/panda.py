"""Franka Emika Panda, modified (Craig) DH."""

from __future__ import annotations

import math

import numpy as np

from qpik import spatial
from qpik.dh import DHRow
from qpik.robot import Robot

# a_{i-1} (m), d_i (m), alpha_{i-1} (rad)
_TABLE = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
)
_Q_MIN = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973)
_Q_MAX = (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973)
_V_MAX = (2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100)
_A_MAX = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)
FLANGE = 0.107  # m along z7


def panda() -> Robot:
    """The Panda with Franka's published modified DH parameters and joint limits
    (Franka Control Interface documentation, "Robot and interface specifications").

    ``tool`` is the flange, 0.107 m along z7. ``q_neutral`` is Franka's ready pose
    ``[0, -π/4, 0, -3π/4, 0, π/2, π/4]``.
    """
    rows = [
        DHRow(a=a, alpha=alpha, d=d, q_min=lo, q_max=hi, v_max=v, a_max=acc)
        for (a, d, alpha), lo, hi, v, acc in zip(_TABLE, _Q_MIN, _Q_MAX, _V_MAX, _A_MAX, strict=True)
    ]
    tool = spatial.translation(np.array([0.0, 0.0, FLANGE]))
    quarter = math.pi / 4
    return Robot.from_dh(
        rows,
        convention="modified",
        tool=tool,
        name="panda",
        q_neutral=[0.0, -quarter, 0.0, -3 * quarter, 0.0, 2 * quarter, quarter],
    )
