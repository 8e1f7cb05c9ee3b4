"""Franka Emika Panda, modified (Craig) DH."""

from __future__ import annotations

import math

import numpy as np

from qpik import spatial
from qpik.collision.geometry import LinkGeometry, capsule_between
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
_HAND_YAW = -math.pi / 4  # the Franka Hand's mounting on the flange
# The self-collision capsules of franka_description (robots/common/franka_arm.xacro and
# end_effectors/common/franka_hand.xacro): frame, centre (m, in that frame), axis, radius
# without the xacro's safety_distance, segment length (m).
_CAPSULES = (
    ("base", (-0.075, 0.0, 0.06), "x", 0.06, 0.03),
    ("link1", (0.0, 0.0, -0.1915), "z", 0.06, 0.283),
    ("link2", (0.0, 0.0, 0.0), "z", 0.06, 0.12),
    ("link3", (0.0, 0.0, -0.145), "z", 0.06, 0.15),
    ("link4", (0.0, 0.0, 0.0), "z", 0.06, 0.12),
    ("link5", (0.0, 0.0, -0.26), "z", 0.06, 0.10),
    ("link5", (0.0, 0.08, -0.13), "z", 0.025, 0.14),
    ("link6", (0.0, 0.0, -0.03), "z", 0.05, 0.08),
    ("link7", (0.0, 0.0, 0.01), "z", 0.04, 0.14),
    ("link7", (0.06, 0.0, 0.082), "x", 0.03, 0.01),  # in link7 turned by π/4 about z
    ("tool", (0.0, 0.0, 0.04), "y", 0.04, 0.1),  # the hand, turned by -π/4 about z
    ("tool", (0.0, 0.0, 0.10), "y", 0.02, 0.1),
)


def panda() -> Robot:
    """The Panda with Franka's published modified DH parameters and joint limits
    (Franka Control Interface documentation, "Robot and interface specifications").

    ``tool`` is the flange, 0.107 m along z7. ``q_neutral`` is Franka's ready pose
    ``[0, -π/4, 0, -3π/4, 0, π/2, π/4]``.

    ``geometry`` is Franka's own self-collision model (franka_description, the capsules
    of ``franka_arm.xacro`` and ``franka_hand.xacro``, radii without its 3 cm safety
    margin): 12 capsules, two on link 5 (the elbow housing and the wrist bulge), two on
    link 7 and two for the Franka Hand on the flange. The frames of the modified DH
    table are the URDF's link frames, so the capsules sit where franka_description puts
    them.
    """
    rows = [
        DHRow(a=a, alpha=alpha, d=d, q_min=lo, q_max=hi, v_max=v, a_max=acc)
        for (a, d, alpha), lo, hi, v, acc in zip(_TABLE, _Q_MIN, _Q_MAX, _V_MAX, _A_MAX, strict=True)
    ]
    tool = spatial.translation(np.array([0.0, 0.0, FLANGE]))
    quarter = math.pi / 4
    robot = Robot.from_dh(
        rows,
        convention="modified",
        tool=tool,
        name="panda",
        q_neutral=[0.0, -quarter, 0.0, -3 * quarter, 0.0, 2 * quarter, quarter],
    )
    robot.add_geometry(_geometry())
    return robot


def _geometry() -> list[LinkGeometry]:
    axes = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}
    turn = {"link7": spatial.rot_z(math.pi / 4), "tool": spatial.rot_z(_HAND_YAW)}
    model = []
    for k, (frame, centre, axis, radius, length) in enumerate(_CAPSULES):
        R = turn.get(frame, np.eye(3))
        c, half = R @ np.asarray(centre), 0.5 * length * (R @ axes[axis])
        name = "hand" if frame == "tool" else frame
        model.append(capsule_between(f"{name}_{k}", frame, radius, c - half, c + half))
    return model
