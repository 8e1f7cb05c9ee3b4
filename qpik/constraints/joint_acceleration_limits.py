r"""Joint acceleration limits against the previous step's rates, with braking room."""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from qpik._checks import non_negative, positive_limits
from qpik.constraints.base import Constraint, ConstraintRows
from qpik.context import BuildContext
from qpik.exceptions import InvalidInputError


class JointAccelerationLimits(Constraint):
    r""":math:`\dot q_{prev} - a\,\Delta t \le \dot q \le \dot q_{prev} + a\,\Delta t`, with
    :math:`\dot q_{prev}` the controller's previous command (zero after ``reset``) and
    :math:`a` = ``a_max`` (default the robot's; rad/s² or m/s², scalar or per joint). A
    robot that lacks a limit for some joint (``inf``: most URDFs, and the built-in UR5e,
    iiwa14 and PUMA 560, whose makers publish none) makes the default an error rather
    than a bound that bounds nothing; pass ``a_max`` (``inf`` where meant).

    A joint that may only decelerate at :math:`a` cannot stop at once, so next to
    position limits these bounds alone can leave no feasible rate. With ``braking``
    (default on) the rate towards each limit is also kept small enough to stop in time
    with steps of :math:`\Delta t`:

    .. math:: \dot q \le \max\big(0,\ \sqrt{2 a\,(q_{max} - m - q)^+} - a\Delta t/2\big)

    (and symmetrically towards :math:`q_{min} + m`). This is the largest rate v from which
    braking at :math:`a` keeps :math:`\sum_k \Delta t\,(v - k a\Delta t)^+` within the remaining
    distance; it implies the no-overshoot position bound, and if last step's rate obeyed
    it, braking at :math:`a` obeys it in this step, so position and acceleration limits
    stay feasible together. Pass the same ``margin`` m as to
    :class:`~qpik.constraints.JointPositionLimits`. Joints without an acceleration limit
    or without position limits get no braking bound.

    Args:
        a_max: the acceleration limit :math:`a`, rad/s² or m/s², a scalar or shape ``(n,)``
            (default the robot's ``a_max``, which must be finite for every joint).
        braking: also bound the rate towards each position limit so that the joint can
            stop in time.
        margin: m ≥ 0 (rad or m), the position limits' margin the braking bound keeps.

    Raises:
        InvalidInputError: a limit that is not positive, or a negative margin; at the build,
            a robot without acceleration limits and no ``a_max``.
    """

    fixed_after_build = ("a_max", "braking", "margin")

    def __init__(
        self, a_max: Any = None, braking: bool = True, margin: float = 0.0, name: str | None = None
    ) -> None:
        super().__init__(name)
        self.a_max = None if a_max is None else positive_limits(a_max, "a_max")
        self.braking = bool(braking)
        self.margin = non_negative(margin, "margin")

    def accelerations(self, ctx: BuildContext) -> np.ndarray:
        """The limit of each joint: ``a_max``, or the robot's when it has one for every joint.

        Args:
            ctx: the build context.

        Returns:
            numpy.ndarray: shape ``(n,)``, rad/s² or m/s².

        Raises:
            InvalidInputError: no ``a_max`` was given and the robot lacks a limit.
        """
        a = self._joint_limits(ctx, "a_max", self.a_max)
        unlimited = [name for name, limit in zip(ctx.robot.joint_names, a, strict=True) if math.isinf(limit)]
        if self.a_max is None and unlimited:
            raise InvalidInputError(
                f"JointAccelerationLimits(): robot {ctx.robot.name!r} has no acceleration limit for "
                f"{', '.join(unlimited)}; pass a_max=... (rad/s², one number or one per joint), "
                "or give the robot limits with robot.with_limits(a_max=...)"
            )
        return a

    def joint_limits(self, ctx: BuildContext) -> dict[str, np.ndarray]:
        return {"a_max": self.accelerations(ctx)}

    def build(self, ctx: BuildContext) -> ConstraintRows:
        n = ctx.q.numel()
        a = self.accelerations(ctx)
        lb = ctx.qd_prev - ca.DM(a) * ctx.dt
        ub = ctx.qd_prev + ca.DM(a) * ctx.dt
        if self.braking:
            hi = self._joint_limits(ctx, "q_max") - self.margin
            lo = self._joint_limits(ctx, "q_min") + self.margin
            up = [_stop_rate(a[j], hi[j] - ctx.q[j], ctx.dt) for j in range(n)]
            down = [_stop_rate(a[j], ctx.q[j] - lo[j], ctx.dt) for j in range(n)]
            ub = ca.fmin(ub, ca.vertcat(*up))
            lb = ca.fmax(lb, -ca.vertcat(*down))
        return ConstraintRows(lb=lb, ub=ub)

    def __repr__(self) -> str:
        limit = "robot" if self.a_max is None else self.a_max
        return f"JointAccelerationLimits(a_max={limit}, braking={self.braking})"


def _stop_rate(a: float, distance: ca.SX, dt: ca.SX) -> ca.SX:
    if math.isinf(a):  # (an infinite distance gives inf below, as it should)
        return ca.SX(math.inf)
    return ca.fmax(0.0, ca.sqrt(2.0 * a * ca.fmax(distance, 0.0)) - 0.5 * a * dt)
