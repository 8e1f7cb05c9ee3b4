"""Unimation PUMA 560, standard DH."""

from __future__ import annotations

import math

from qpik.collision.geometry import capsules_between_origins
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

    ``geometry``: capsules around the upper arm (0.08 m), the shoulder offset (0.06 m)
    and the forearm to the wrist centre (0.06 m)
    (:func:`~qpik.collision.capsules_between_origins`); the sources give no link
    diameters, so the radii are estimates. The DH origins of the base and the wrist
    coincide with their neighbours', so those links get no shape of their own.
    """
    rows = [
        DHRow(a=a, alpha=alpha, d=d, q_min=lo * _DEG, q_max=hi * _DEG, v_max=_V_MAX)
        for a, alpha, d, (lo, hi) in _TABLE
    ]
    robot = Robot.from_dh(rows, name="puma560", q_neutral=[0.0, math.pi / 4, -math.pi, 0.0, math.pi / 4, 0.0])
    robot.add_geometry(capsules_between_origins(robot, [0.1, 0.08, 0.06, 0.06, 0.05, 0.05, 0.05]))
    return robot
