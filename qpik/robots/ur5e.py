"""Universal Robots UR5e, standard DH."""

from __future__ import annotations

import math

from qpik.collision.geometry import capsules_between_origins
from qpik.dh import DHRow
from qpik.robot import Robot

_D = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
_A = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)


def ur5e() -> Robot:
    """The UR5e with Universal Robots' published standard DH parameters ("DH parameters for
    calculations of kinematics and dynamics", Universal Robots support) and the UR5e
    technical specifications: every joint ±360°, 180°/s.

    The datasheet gives no joint acceleration limits, so ``a_max`` is unbounded.
    ``q_neutral`` is an elbow-up pose ``[0, -π/2, π/2, -π/2, -π/2, 0]`` away from the
    shoulder, elbow and wrist singularities.

    ``geometry``: one capsule per link around the segment between consecutive DH
    origins (:func:`~qpik.collision.capsules_between_origins`): the base column 0.075 m
    (the datasheet's Ø 149 mm footprint), upper arm 0.06 m, forearm 0.05 m, the three
    wrist links 0.045 m. The datasheet gives no tube diameters: those radii are
    estimates that enclose the links' tubes, and the DH segments run along the arm's
    plane, not through its shoulder and elbow offsets (0.138 m and 0.131 m to the
    side, which cancel along the forearm).
    """
    rows = [
        DHRow(a=a, alpha=alpha, d=d, q_min=-2 * math.pi, q_max=2 * math.pi, v_max=math.pi)
        for a, alpha, d in zip(_A, _ALPHA, _D, strict=True)
    ]
    half = math.pi / 2
    robot = Robot.from_dh(rows, name="ur5e", q_neutral=[0.0, -half, half, -half, -half, 0.0])
    robot.add_geometry(capsules_between_origins(robot, [0.075, 0.06, 0.05, 0.045, 0.045, 0.045, 0.045]))
    return robot
