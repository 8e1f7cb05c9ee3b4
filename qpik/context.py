"""What tasks and constraints see while a problem is built."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import casadi as ca

from qpik.parameters import ParameterSymbols, Parametrized
from qpik.robot import Robot
from qpik.symbolic_chain import SymbolicChain

Expr = ca.SX | ca.DM
"""A symbolic expression, or a constant one."""


@dataclass(frozen=True)
class BuildContext:
    """What a task or constraint may use to build its symbolic terms.

    Attributes:
        robot (Robot): the robot the problem is built for.
        chain (SymbolicChain): its symbolic kinematics (``pose(frame)``, ``jacobian(frame)``).
        q (casadi.SX): the joint positions, n×1 (rad or m).
        dt (casadi.SX): the step, 1×1 (s).
        qd_prev (casadi.SX): the previous command, n×1 (rad/s or m/s).
        params (dict[str, casadi.SX]): the owner's parameter symbols by name.
        part_params (dict[int, dict[str, casadi.SX]]): those of the owner's parts, by id
            (read them with :meth:`params_of`).
        limits (Mapping[str, tuple[float, ...]]): the tightest joint limits the problem's
            constraints impose, by kind (``"v_max"`` in rad/s or m/s, ``"a_max"`` in rad/s²
            or m/s²: one value per joint, from
            :meth:`~qpik.constraints.Constraint.joint_limits`), so that a constraint can keep
            its rows within what the arm can do (brake, say).
    """

    robot: Robot
    chain: SymbolicChain
    q: ca.SX
    dt: ca.SX
    qd_prev: ca.SX
    params: dict[str, ca.SX]
    part_params: dict[int, dict[str, ca.SX]] = field(default_factory=dict)
    limits: Mapping[str, tuple[float, ...]] = field(default_factory=dict)  # the problem's joint limits

    def with_params(
        self, params: dict[str, ca.SX], part_params: dict[int, dict[str, ca.SX]] | None = None
    ) -> BuildContext:
        """The same context for another owner's parameters (and its parts').

        Args:
            params: the owner's parameter symbols by name.
            part_params: its parts' symbols, by id (default none).

        Returns:
            BuildContext: a copy with those parameters.
        """
        return replace(self, params=params, part_params=part_params or {})

    def for_owner_in(
        self, owner: Parametrized, symbols: Mapping[int, tuple[ca.SX, dict[str, ca.SX]]]
    ) -> BuildContext:
        """This context for ``owner``, its parameter symbols (and its parts') taken from
        ``symbols``.

        Args:
            owner: a task, constraint or other parameter owner.
            symbols: id of each owner → its
                :meth:`~qpik.parameters.Parametrized.parameter_symbols`.

        Returns:
            BuildContext: a copy for ``owner``.
        """
        parts = {id(p): symbols[id(p)][1] for p in owner.parts() if id(p) in symbols}
        own = symbols[id(owner)][1] if id(owner) in symbols else ParameterSymbols(owner, {})
        return self.with_params(own, parts)

    def params_of(self, part: Parametrized) -> dict[str, ca.SX]:
        """The parameter symbols of one of the owner's :meth:`~qpik.parameters.Parametrized.parts`.

        Args:
            part: one of the owner's parts.

        Returns:
            dict[str, casadi.SX]: its parameter symbols by name.
        """
        return self.part_params[id(part)]

    @staticmethod
    def for_owner(robot: Robot, owner: Parametrized) -> tuple[BuildContext, ca.SX]:
        """A fresh context (new dt and qd_prev symbols) for one owner, and its parameter symbol.

        Args:
            robot: the robot.
            owner: a task, constraint or other parameter owner.

        Returns:
            tuple[BuildContext, casadi.SX]: the context and the owner's parameter vector symbol.
        """
        chain = robot.symbolic
        symbol, params = owner.parameter_symbols()
        ctx = BuildContext(robot, chain, chain.q, ca.SX.sym("dt"), ca.SX.sym("qd_prev", robot.n), params)
        return ctx, symbol
