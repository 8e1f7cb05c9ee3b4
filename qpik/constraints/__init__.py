"""Constraints: bounds and rows linear in the joint rates (one file per constraint)."""

from qpik.constraints.base import Constraint, ConstraintRows
from qpik.constraints.collision_avoidance import CollisionAvoidance
from qpik.constraints.joint_acceleration_limits import JointAccelerationLimits
from qpik.constraints.joint_position_limits import JointPositionLimits
from qpik.constraints.joint_velocity_limits import JointVelocityLimits

__all__ = [
    "CollisionAvoidance",
    "Constraint",
    "ConstraintRows",
    "JointAccelerationLimits",
    "JointPositionLimits",
    "JointVelocityLimits",
]
