r"""The constraint interface: bounds on the joint rates and rows linear in them.

A constraint contributes bounds :math:`lb \le \dot q \le ub` (n each; ±inf where
it does not bound a joint) and/or rows :math:`l \le C\dot q \le u`, as CasADi SX
expressions in ``ctx.q``, ``ctx.dt``, ``ctx.qd_prev`` and its parameters.

Numeric rows: a constraint whose data cannot be written symbolically (a collision
distance from python-fcl, say) declares parameters for it (``self.parameter(name,
value)`` in ``__init__``) and overrides
:meth:`Constraint.update`, which the controller calls with the current ``q``
before every step; ``update`` writes the numbers (distances, witness points) into
the parameters, and :meth:`Constraint.build` uses them symbolically (e.g. a row
:math:`n^T J_p(q, r)\,\dot q \ge -(d - d_{min})/\Delta t` with the witness point
:math:`r` a parameter and :math:`J_p` from ``ctx.chain.jacobian(frame, r)``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from qpik._checks import owner_name
from qpik.context import BuildContext, Expr
from qpik.exceptions import InvalidInputError
from qpik.parameters import Parametrized


@dataclass(frozen=True)
class StagedRows:
    """Rows computed by a function of their own, run right after the problem's:
    ``function`` maps ``(q, dt, qd_prev, *arrays of owners)`` to ``C`` (stored transposed, n × r),
    ``l`` and ``u`` (1 × r each), which it writes over the problem's rows, and optionally
    ``contact`` (1: more than 0 when the rows read ``qd_prev``). For rows whose
    cost is worth branching on (collision pairs far apart skip their narrow phase),
    which one SX expression cannot do. A row whose l and u are both infinite is off, and
    its C need not be written.

    ``split`` (optional) is the same function in two parts, ``(prelude, rest)``:
    ``prelude`` maps ``(q, *arrays of owners)`` to one vector (kinematics, say) that the
    problem's compiled function computes with its own terms, sharing what they share,
    and ``rest`` maps ``(q, dt, qd_prev, *arrays of owners, that vector)`` to the outputs
    of ``function``; the per-step controller then runs ``rest`` (one function call and
    one forward kinematics fewer). ``native`` may build the compiled form of what runs
    (``rest`` when split) its own way (:class:`~qpik.compiled.CompiledFunction`)."""

    function: ca.Function
    owners: tuple[Parametrized, ...]
    native: Callable[[], ca.Function | None] | None = None  # see CompiledFunction
    split: tuple[ca.Function, ca.Function] | None = None

    @property
    def count(self) -> int:
        """The number of rows."""
        return int(self.function.size_out(0)[1])


@dataclass(frozen=True)
class NumericRows:
    """Rows computed in numpy after the compiled functions (for geometry CasADi cannot
    express, such as meshes through python-fcl): ``fill(q, dt, qd_prev, C, l, u)`` writes
    ``count`` rows into the blocks it is given and says whether they read ``qd_prev``
    (pairs in contact)."""

    count: int
    fill: Callable[[np.ndarray, float, np.ndarray, np.ndarray, np.ndarray, np.ndarray], bool]


@dataclass(frozen=True)
class ConstraintRows:
    r"""What a constraint adds to the QP: bounds :math:`lb \le \dot q \le ub` and rows
    :math:`l \le C\dot q \le u` (rad/s or m/s for the bounds; each row in its own unit).

    Attributes:
        lb: lower bounds on the joint rates, n×1 (-inf where a joint is not bounded), or None.
        ub: upper bounds on the joint rates, n×1 (inf where a joint is not bounded), or None.
        C: the rows, r×n, or None.
        l: the rows' lower values, r×1 (or a number), or None.
        u: the rows' upper values, r×1 (or a number), or None.
        labels: an optional name per row, for error messages.
        stage (StagedRows | None): rows from a compiled function of their own (then ``C``,
            ``l``, ``u`` stay None).
        numeric (NumericRows | None): rows written in numpy, after the staged rows.
        limit (int | None): at most this many of the rows reach the QP at once.
    """

    lb: Expr | None = None
    ub: Expr | None = None
    C: Expr | None = None
    l: Expr | float | None = None
    u: Expr | float | None = None
    labels: Sequence[str] | None = None
    stage: StagedRows | None = None
    numeric: NumericRows | None = None  # after the staged rows
    limit: int | None = None  # at most this many of the rows reach the QP at once

    @property
    def placeholders(self) -> int:
        """Rows the compiled problem leaves to a stage or to numpy."""
        return (0 if self.stage is None else self.stage.count) + (
            0 if self.numeric is None else self.numeric.count
        )

    @property
    def count(self) -> int:
        """The number of rows."""
        if self.stage is not None or self.numeric is not None:
            return self.placeholders
        return 0 if self.C is None else int(self.C.shape[0])


class Constraint(Parametrized, ABC):
    """Base class of all constraints. ``hard`` ones are never relaxed by
    ``Controller(on_infeasible="relax")``. When the QP has no solution, the rows of a
    ``relaxable`` constraint that exclude q̇ = 0 are widened to admit it and the QP is
    solved again (see :class:`~qpik.constraints.CollisionAvoidance`).

    Args:
        name: what an export (:func:`qpik.export`) calls it; default its class name in snake
            case and its index in the controller's list (``joint_velocity_limits_1``).

    Attributes:
        hard (bool): never relaxed.
        relaxable (bool): rows that exclude q̇ = 0 may be widened when the QP is infeasible.
    """

    hard: bool = False
    relaxable: bool = False

    def __init__(self, name: str | None = None) -> None:
        super().__init__()
        self.name = owner_name(name)

    @abstractmethod
    def build(self, ctx: BuildContext) -> ConstraintRows:
        """The symbolic bounds and rows of this constraint.

        Args:
            ctx: the build context: ``ctx.q`` (n×1, rad or m), ``ctx.dt`` (s), ``ctx.qd_prev``
                (n×1, rad/s or m/s), ``ctx.chain``, ``ctx.params``, ``ctx.limits``.

        Returns:
            ConstraintRows: bounds and/or rows, linear in q̇.
        """

    def update(self, q: np.ndarray) -> None:
        """Write numeric, per-step data into this constraint's parameters (default: nothing).

        Args:
            q: the current joint positions, shape ``(n,)`` (rad or m).
        """

    def joint_limits(self, ctx: BuildContext) -> dict[str, np.ndarray]:
        """The joint limits this constraint imposes by kind (``"v_max"`` in rad/s,
        ``"a_max"`` in rad/s², one value per joint): the other constraints of the problem
        read the tightest of each kind in ``ctx.limits`` (default: none).

        Args:
            ctx: the build context.

        Returns:
            dict[str, numpy.ndarray]: kind → shape ``(n,)``.
        """
        return {}

    def violation(self, robot: Any, q: np.ndarray) -> float:
        """How far the configuration ``q`` lies outside the set this constraint keeps the
        arm in, in its own units (m for distances); 0 inside it, and always 0 for a
        constraint on the joint rates alone (the default). Where the rows of a constraint
        only stop a violation from growing (a start inside an obstacle's margin), this
        says that it is there: :func:`qpik.solve_ik` accepts no q with a violation.

        Args:
            robot: the robot.
            q: joint positions, shape ``(n,)`` (rad or m).

        Returns:
            float: ≥ 0, in the constraint's units (m for distances, rad or m for joints).
        """
        return 0.0

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"

    @property
    def has_update(self) -> bool:
        """Whether the constraint overrides :meth:`update` (the controller calls it each step)."""
        return type(self).update is not Constraint.update

    @staticmethod
    def _joint_limits(ctx: BuildContext, name: str, override: np.ndarray | None = None) -> np.ndarray:
        """The robot's ``name`` limits, or ``override`` (a scalar or one value per joint)."""
        n = ctx.q.numel()
        if override is None:
            return np.asarray(getattr(ctx.robot, name), dtype=float)
        if override.ndim == 0:
            return np.full(n, float(override))
        if override.shape != (n,):
            raise InvalidInputError(f"{name} must be a scalar or have {n} values, got shape {override.shape}")
        return override
