r"""What every IK method shares: the target, the compiled pose error, seeds within the limits.

The error of :math:`q` is the frame task's, :math:`e = [p_d - p;\ \log(R_d R^T)]` (world
frame; the orientation rows dropped with ``position_only``), with its exact task matrix
:math:`A = -\partial e/\partial q` (:mod:`qpik.tasks.pose_task`): one compiled call gives
both at any q.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from qpik import spatial
from qpik._checks import rigid_transform, vector_fast
from qpik.exceptions import FrameNotFoundError, InvalidInputError
from qpik.robot import Robot

UNLIMITED = np.pi  # seeds for a joint without limits are drawn from [-π, π]


class Target:
    """The target pose of one solve on ``robot``'s ``frame`` and the arrays its methods share:
    ``lo``/``hi`` (the limits), ``T`` (the target, row-major, 16), the error and its rows."""

    def __init__(
        self, robot: Robot, target: Any, frame: str | None, position_only: bool, checked: bool = True
    ) -> None:
        self.robot = robot
        self.frame = robot.tip if frame is None else frame
        if self.frame not in robot.frame_names:
            raise FrameNotFoundError(self.frame, robot.frame_names)
        # checked=False: only shape and type here; the method's compiled iteration checks
        # that the pose is finite and rigid on its first call (qpik.ik.iteration)
        self.pose = rigid_transform(target, "target") if checked else vector_fast(target, (4, 4), "target")
        self.position_only = bool(position_only)
        self.rows = 3 if position_only else 6
        self.lo, self.hi = robot.q_min, robot.q_max
        self.T = self.pose.reshape(-1)

    def seed(self, rng: np.random.Generator) -> np.ndarray:
        """A random configuration within the limits (±π where a joint has none)."""
        lo = np.where(np.isfinite(self.lo), self.lo, -UNLIMITED)
        hi = np.where(np.isfinite(self.hi), self.hi, UNLIMITED)
        return rng.uniform(lo, hi)

    def start(self, q: np.ndarray) -> np.ndarray:
        """A start ``q`` (a float64 vector of n) clipped to the limits; raises if not finite."""
        if not np.all(np.isfinite(q)):
            raise InvalidInputError(f"q0 contains NaN or inf: {q}")
        return self.clip(q)

    def clip(self, q: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(q, self.lo), self.hi)

    def errors(self, q: np.ndarray) -> tuple[float, float]:
        """Position (m) and orientation (rad, 0 with ``position_only``) error of q."""
        e = spatial.pose_error(self.robot.fk(q, self.frame), self.pose)
        return float(np.linalg.norm(e[:3])), 0.0 if self.position_only else float(np.linalg.norm(e[3:]))


def symbolic_error(robot: Robot, frame: str, position_only: bool) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """``(q, T_target (16, row-major), e, A)`` as SX: the frame task's error and exact
    task matrix (see the module docstring)."""
    chain = robot.symbolic
    T_d = ca.SX.sym("target", 16)
    pose = chain.pose(frame)
    target = ca.reshape(T_d, 4, 4).T
    e_p = target[:3, 3] - pose[:3, 3]
    J = chain.jacobian(frame)
    if position_only:
        return chain.q, T_d, e_p, J[:3, :]
    e_R = spatial.so3_log(target[:3, :3] @ pose[:3, :3].T)
    E = spatial.so3_right_jacobian_inverse(e_R)
    return chain.q, T_d, ca.vertcat(e_p, e_R), ca.vertcat(J[:3, :], E @ J[3:, :])
