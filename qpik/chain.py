r"""The data model of a serial chain: joints, and the ordered steps from base to tip.

A chain is a sequence of three kinds of step, walked from the world frame out:

- :class:`Fixed` — a constant 4×4 transform;
- :class:`Move` — the motion of joint ``j``: a rotation :math:`R(\hat a, q_j + o_j)`
  (revolute) or a translation :math:`(q_j + o_j)\hat a` (prismatic) along the
  joint's unit axis :math:`\hat a`, with offset :math:`o_j`;
- :class:`Frame` — a named frame at the current point of the walk.

DH tables and URDF files both compile to this one form, so kinematics, export
and every later consumer are written once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from qpik import spatial

JointKind = Literal["revolute", "prismatic"]


@dataclass(frozen=True)
class Joint:
    """One actuated joint with its limits (rad, rad/s, rad/s² or m, m/s, m/s²)."""

    name: str
    kind: JointKind
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    offset: float = 0.0
    q_min: float = -math.inf
    q_max: float = math.inf
    v_max: float = math.inf
    a_max: float = math.inf

    def offset_transform(self) -> np.ndarray:
        """The 4×4 motion of the joint's ``offset`` (its value at q = 0): a turn about the
        axis, or a slide along it. Model writers fold it into the joint's placement."""
        axis = np.array(self.axis)
        if self.kind == "revolute":
            return spatial.transform(spatial.rotation_about(axis, self.offset))
        return spatial.translation(self.offset * axis)


@dataclass(frozen=True)
class Fixed:
    """A constant transform (4×4)."""

    transform: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class Move:
    """The motion of joint number ``joint`` (index into the robot's joints)."""

    joint: int


@dataclass(frozen=True)
class Frame:
    """A named frame at this point of the chain."""

    name: str


Step = Fixed | Move | Frame


def merge_fixed(steps: list[Step]) -> list[Step]:
    """Multiply runs of consecutive fixed transforms into one, so the symbolic graph stays small."""
    merged: list[Step] = []
    for step in steps:
        if isinstance(step, Fixed) and merged and isinstance(merged[-1], Fixed):
            merged[-1] = Fixed(merged[-1].transform @ step.transform)
        else:
            merged.append(step)
    return [s for s in merged if not (isinstance(s, Fixed) and np.array_equal(s.transform, np.eye(4)))]
