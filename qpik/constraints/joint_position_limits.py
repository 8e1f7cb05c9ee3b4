r"""Joint position limits as bounds on the joint rates, with no overshoot after integration."""

from __future__ import annotations

import casadi as ca

from qpik._checks import non_negative
from qpik.constraints.base import Constraint, ConstraintRows
from qpik.context import BuildContext


class JointPositionLimits(Constraint):
    r"""Keep :math:`q + \Delta t\,\dot q` inside :math:`[q_{min} + m,\ q_{max} - m]`:

    .. math:: \min\!\Big(0, \frac{q_{min} + m - q}{\Delta t}\Big) \le \dot q \le
              \max\!\Big(0, \frac{q_{max} - m - q}{\Delta t}\Big)

    Inside the limits this is exactly "no overshoot after the Euler step". Outside them
    (a start past a limit) the bound only forbids moving further out; the joint may stay
    or come back, so the bound always contains :math:`\dot q = 0` and never makes the QP
    infeasible on its own. ``margin`` :math:`m` (rad or m) keeps a distance from the limits.
    Joints without limits are not bounded.

    Args:
        margin: m ≥ 0, rad (revolute) or m (prismatic).

    Raises:
        InvalidInputError: a negative or non-finite margin.
    """

    fixed_after_build = ("margin",)

    hard = True  # never relaxed: no command past a joint limit

    def __init__(self, margin: float = 0.0, name: str | None = None) -> None:
        super().__init__(name)
        self.margin = non_negative(margin, "margin")

    def build(self, ctx: BuildContext) -> ConstraintRows:
        lo = ca.DM(self._joint_limits(ctx, "q_min") + self.margin)
        hi = ca.DM(self._joint_limits(ctx, "q_max") - self.margin)
        return ConstraintRows(lb=ca.fmin(0.0, (lo - ctx.q) / ctx.dt), ub=ca.fmax(0.0, (hi - ctx.q) / ctx.dt))

    def __repr__(self) -> str:
        return f"JointPositionLimits(margin={self.margin:g})"
