r"""The joint limits a horizon enforces, read from the constraints a user composes.

The MPC applies the limits exactly on every stage rather than through the per-step
controller's one-step bounds: :class:`~qpik.constraints.JointPositionLimits` bounds
every predicted :math:`q_k`, :class:`~qpik.constraints.JointVelocityLimits` every
input, :class:`~qpik.constraints.JointAccelerationLimits` every difference of
consecutive inputs (the first against the previous command). Several constraints of
one kind intersect. :class:`~qpik.constraints.CollisionAvoidance` becomes rows on every
stage (:mod:`qpik.mpc.collision_rows`). Any other constraint raises
:class:`~qpik.InvalidInputError` when the MPC is built.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from qpik.constraints import (
    CollisionAvoidance,
    JointAccelerationLimits,
    JointPositionLimits,
    JointVelocityLimits,
)
from qpik.constraints.base import Constraint
from qpik.context import BuildContext
from qpik.exceptions import InvalidInputError
from qpik.robot import Robot

ROOM = 1e-7
"""rad (or m): plans keep this far inside the position limits, so that a backend's
tolerance-sized overshoot of one plan never leaves the next step without a feasible rate."""

SUPPORTED = (JointPositionLimits, JointVelocityLimits, JointAccelerationLimits, CollisionAvoidance)


@dataclass(frozen=True)
class HorizonLimits:
    """Per joint: positions ``lo`` ≤ q ≤ ``hi`` (margins applied), rates ≤ ``v`` in size,
    rate changes ≤ ``a``·Δt in size; ±inf where nothing bounds a joint."""

    lo: np.ndarray
    hi: np.ndarray
    v: np.ndarray
    a: np.ndarray


def horizon_limits(robot: Robot, constraints: Sequence[Constraint]) -> HorizonLimits:
    """The intersection of the joint limits among ``constraints`` (see the module docstring)."""
    n = robot.n
    lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
    v, a = np.full(n, np.inf), np.full(n, np.inf)
    for c in constraints:
        if not isinstance(c, SUPPORTED):
            names = ", ".join(k.__name__ for k in SUPPORTED)
            raise InvalidInputError(f"the MPC cannot apply {c!r} over its horizon; it takes {names}")
        if isinstance(c, CollisionAvoidance):
            continue
        ctx, _ = BuildContext.for_owner(robot, c)
        if isinstance(c, JointPositionLimits):
            lo = np.maximum(lo, c._joint_limits(ctx, "q_min") + c.margin)
            hi = np.minimum(hi, c._joint_limits(ctx, "q_max") - c.margin)
        elif isinstance(c, JointVelocityLimits):
            v = np.minimum(v, c._joint_limits(ctx, "v_max", c.v_max))
        else:
            a = np.minimum(a, c.accelerations(ctx))
    if np.any(lo > hi):
        j = int(np.argmax(lo > hi))
        raise InvalidInputError(f"the position limits leave no room on {robot.joint_names[j]}")
    room = np.minimum(ROOM, 0.25 * (hi - lo))
    return HorizonLimits(lo + room, hi - room, v, a)
