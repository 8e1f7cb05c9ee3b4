"""KUKA LBR iiwa 14 R820, standard DH (7 DOF, redundant)."""

from __future__ import annotations

import math

from qpik.collision.geometry import capsules_between_origins
from qpik.dh import DHRow
from qpik.robot import Robot

_DEG = math.pi / 180.0
_D = (0.36, 0.0, 0.42, 0.0, 0.4, 0.0, 0.126)
_ALPHA = (-math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, math.pi / 2, 0.0)
_RANGE_DEG = (170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0)
_SPEED_DEG = (85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0)


def iiwa14() -> Robot:
    """The LBR iiwa 14 R820 with the link lengths, joint ranges and joint speeds of KUKA's
    "LBR iiwa 7 R800, LBR iiwa 14 R820 Specifications" (base to shoulder 0.36 m, shoulder to
    elbow 0.42 m, elbow to wrist 0.40 m, wrist to flange 0.126 m), as a standard DH chain
    whose zero pose stands straight up. ``tool`` is the flange.

    Seven joints for six task dimensions: the arm has a one-dimensional self-motion (the
    notes' §3.0.1). ``q_neutral`` is a bent pose ``[0, 0.5, 0, -1.5, 0, 1.0, 0]``.

    ``geometry``: a capsule around each of the four segments between joint centres
    (:func:`~qpik.collision.capsules_between_origins`; base to shoulder, shoulder to
    elbow, elbow to wrist, wrist to flange) of radius 0.07, 0.065, 0.06 and 0.05 m.
    KUKA's specification gives the lengths, not the housing diameters: the radii are
    estimates that enclose the links.
    """
    rows = [
        DHRow(a=0.0, alpha=alpha, d=d, q_min=-r * _DEG, q_max=r * _DEG, v_max=v * _DEG)
        for d, alpha, r, v in zip(_D, _ALPHA, _RANGE_DEG, _SPEED_DEG, strict=True)
    ]
    robot = Robot.from_dh(rows, name="iiwa14", q_neutral=[0.0, 0.5, 0.0, -1.5, 0.0, 1.0, 0.0])
    radii = [0.07, 0.07, 0.065, 0.065, 0.06, 0.06, 0.05, 0.05]  # zero-length segments get none
    robot.add_geometry(capsules_between_origins(robot, radii))
    return robot
