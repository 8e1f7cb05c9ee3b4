"""What tasks and constraints see while a problem is built."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca

from qpik.symbolic_chain import SymbolicChain

if TYPE_CHECKING:
    from qpik.parameters import Parametrized
    from qpik.robot import Robot

Expr = ca.SX | ca.DM
"""A symbolic expression, or a constant one."""


@dataclass(frozen=True)
class BuildContext:
    """What a task or constraint may use to build its symbolic terms: the robot, its
    symbolic chain, the joint vector ``q`` (SX, n), the step ``dt`` (SX, 1), the previous
    command ``qd_prev`` (SX, n) and the owner's parameter symbols ``params`` by name."""

    robot: Robot
    chain: SymbolicChain
    q: ca.SX
    dt: ca.SX
    qd_prev: ca.SX
    params: dict[str, ca.SX]

    def with_params(self, params: dict[str, ca.SX]) -> BuildContext:
        """The same context for another owner's parameters."""
        return BuildContext(self.robot, self.chain, self.q, self.dt, self.qd_prev, params)

    @staticmethod
    def for_owner(robot: Robot, owner: Parametrized) -> tuple[BuildContext, ca.SX]:
        """A fresh context (new dt and qd_prev symbols) for one owner, and its parameter symbol."""
        chain = robot.symbolic
        symbol, params = owner.parameter_symbols()
        ctx = BuildContext(robot, chain, chain.q, ca.SX.sym("dt"), ca.SX.sym("qd_prev", robot.n), params)
        return ctx, symbol
