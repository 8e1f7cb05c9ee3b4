r"""Joint rate limits."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from qpik._checks import positive_limits
from qpik.constraints.base import Constraint, ConstraintRows
from qpik.context import BuildContext


class JointVelocityLimits(Constraint):
    r""":math:`-v_{max} \le \dot q \le v_{max}`.

    Args:
        v_max: rad/s or m/s, a scalar or shape ``(n,)`` (default the robot's ``v_max``).

    Raises:
        InvalidInputError: a limit that is not positive.
    """

    fixed_after_build = ("v_max",)

    def __init__(self, v_max: Any = None, name: str | None = None) -> None:
        super().__init__(name)
        self.v_max = None if v_max is None else positive_limits(v_max, "v_max")

    def joint_limits(self, ctx: BuildContext) -> dict[str, np.ndarray]:
        return {"v_max": self._joint_limits(ctx, "v_max", self.v_max)}

    def build(self, ctx: BuildContext) -> ConstraintRows:
        v = self._joint_limits(ctx, "v_max", self.v_max)
        return ConstraintRows(lb=ca.DM(-v), ub=ca.DM(v))

    def __repr__(self) -> str:
        return f"JointVelocityLimits(v_max={'robot' if self.v_max is None else self.v_max})"
