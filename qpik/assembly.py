r"""One assembly of tasks and constraints into symbolic terms, for the step and the horizon.

Both solvers of the same terms start here: the per-step problem (:mod:`qpik.problem`,
one QP per step, compiled into one function) and the MPC's stage model and stage terms
(:mod:`qpik.mpc.stage`, :mod:`qpik.mpc.terms`, the same terms at every stage of a
horizon). :class:`SymbolicInputs` makes the symbols a build reads (``q``, ``dt``,
``qd_prev``, one parameter vector per owner) and the context each task and constraint
builds in; :meth:`SymbolicInputs.objectives` gives the tasks' least-squares terms
(:class:`~qpik.tasks.base.TaskObjective`, whose :meth:`~qpik.tasks.base.TaskObjective.normal_terms`
are their :math:`A^T W A` and :math:`A^T W r`) and :meth:`SymbolicInputs.rows` the
constraints' bounds and rows, checked; :func:`combined_bounds` intersects the bounds
(:math:`lb = \max_c lb_c`, :math:`ub = \min_c ub_c`, an interval emptied by less than
1e-10 by rounding taken as the point :math:`lb_j`) and :func:`general_rows` stacks the
rows :math:`l \le C\dot q \le u`. :func:`row_blocks` says where each constraint's rows sit
among them and :func:`row_labels` names them, for both; :class:`StepHooks` runs the
per-step state of tasks and constraints before each solve, for both.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

import casadi as ca
import numpy as np

from qpik.constraints.base import Constraint, ConstraintRows
from qpik.context import BuildContext, Expr
from qpik.exceptions import InvalidInputError
from qpik.parameters import Parametrized
from qpik.robot import Robot
from qpik.tasks.base import Task, TaskObjective

_ROUNDING = 1e-10  # rad/s: intervals emptied by less than this are rounding, not conflict


@dataclass(frozen=True)
class Bounds:
    """The constraints' bounds, combined, and the constraints that gave them."""

    lb: Expr
    ub: Expr
    each_lb: Expr  # n × one column per bounding constraint
    each_ub: Expr
    owners: list[Constraint]


Built = list[tuple[Constraint, ConstraintRows]]
"""Each constraint with the rows its ``build`` gave (checked)."""


class SymbolicInputs:
    """What every build of tasks and constraints on one robot starts from, the per-step
    problem's and the MPC's alike: the symbols ``q`` (n), ``dt`` (1) and ``qd_prev`` (n),
    the parameter ``owners`` of ``items`` (their parts included, each once) with one SX
    vector each (named ``prefix`` + its index), and the base context, whose ``limits`` are
    the tightest joint limits of ``constraints``. :meth:`objectives` and :meth:`rows` build
    the tasks' QP terms and the constraints' rows in it."""

    def __init__(
        self,
        robot: Robot,
        items: Sequence[Parametrized],
        constraints: Sequence[Constraint] = (),
        prefix: str = "p",
    ) -> None:
        chain = robot.symbolic
        self.robot, self.q = robot, chain.q
        self.dt, self.qd_prev = ca.SX.sym("dt"), ca.SX.sym("qd_prev", robot.n)
        self.owners = parameter_owners(items)
        self._symbols = {id(o): o.parameter_symbols(f"{prefix}{i}") for i, o in enumerate(self.owners)}
        self.parameters = [self._symbols[id(o)][0] for o in self.owners]
        base = BuildContext(robot, chain, self.q, self.dt, self.qd_prev, {})
        self.base = replace(base, limits=_tightest(c.joint_limits(base) for c in constraints))

    def context(self, owner: Parametrized) -> BuildContext:
        """The base context with ``owner``'s parameter symbols (and its parts')."""
        return self.base.for_owner_in(owner, self._symbols)

    def symbol(self, owner: Parametrized) -> ca.SX:
        """The parameter vector of one of the owners."""
        return self._symbols[id(owner)][0]

    def objectives(self, tasks: Sequence[Task]) -> list[TaskObjective]:
        """Each task's QP term (:meth:`~qpik.tasks.Task.objective`), in order."""
        return [task.objective(self.context(task)) for task in tasks]

    def rows(self, constraints: Sequence[Constraint]) -> Built:
        """Each constraint's rows, checked for their sizes, in order."""
        n = self.robot.n
        return [(c, _checked(c, c.build(self.context(c)), n)) for c in constraints]


def check_items(tasks: Sequence[Task], constraints: Sequence[Constraint], what: str = "a problem") -> None:
    """Named errors for an empty task list, an item of the wrong kind, or one listed twice
    (``what`` names the thing being made)."""
    if not tasks:
        raise InvalidInputError(f"{what} needs at least one task")
    for task in tasks:
        if not isinstance(task, Task):
            raise InvalidInputError(f"tasks must be qpik tasks, got {task!r}")
    for constraint in constraints:
        if not isinstance(constraint, Constraint):
            raise InvalidInputError(f"constraints must be qpik constraints, got {constraint!r}")
    items = [*tasks, *constraints]
    if len({id(item) for item in items}) != len(items):
        raise InvalidInputError("a task or constraint is listed twice")


def parameter_owners(items: Sequence[Parametrized]) -> list[Parametrized]:
    """Everything with parameters, the items' parts included, each once."""
    seen: dict[int, Parametrized] = {}
    for item in items:
        for owner in (item, *item.parts()):
            if owner.parameters:
                seen.setdefault(id(owner), owner)
    return list(seen.values())


def advancers(items: Sequence[Parametrized]) -> list[Parametrized]:
    """The items and parts with state to carry from step to step
    (:meth:`~qpik.parameters.Parametrized.advance`: an obstacle's estimated twist)."""
    found = {id(o): o for item in items for o in (item, *item.parts())}
    return [o for o in found.values() if type(o).advance is not Parametrized.advance]


@dataclass(frozen=True)
class RowBlock:
    """Where one constraint's rows of one kind sit among the general rows: ``symbolic``
    (written by the compiled function), ``staged`` (by the constraint's own compiled
    stage) or ``numeric`` (in numpy, after the staged ones); ``rows`` is the block's slice
    of the general rows :func:`general_rows` stacks with placeholders."""

    constraint: Constraint
    source: ConstraintRows
    kind: Literal["symbolic", "staged", "numeric"]
    rows: slice


def row_blocks(built: Built) -> list[RowBlock]:
    """Every constraint's blocks of general rows, in the order :func:`general_rows` stacks
    them (a constraint's staged rows before its numeric ones)."""
    blocks, start = [], 0
    for constraint, rows in built:
        if rows.placeholders:
            parts = [("staged", rows.stage), ("numeric", rows.numeric)]
            for kind, part in parts:
                if part is not None:
                    blocks.append(RowBlock(constraint, rows, kind, slice(start, start + part.count)))  # type: ignore[arg-type]
                    start += part.count
        elif rows.count:
            blocks.append(RowBlock(constraint, rows, "symbolic", slice(start, start + rows.count)))
            start += rows.count
    return blocks


def row_labels(built: Built) -> tuple[list[str], np.ndarray]:
    """A name for every general row (its constraint's, with the row's own label where it
    gives one) and the mask of the rows of relaxable constraints, in general-row order."""
    labels: list[str] = []
    relaxable: list[bool] = []
    for constraint, rows in built:
        count = rows.count
        if not count:
            continue
        named = rows.labels if rows.labels is not None else [""] * count
        if len(named) != count:
            raise InvalidInputError(f"{constraint!r} gave {len(named)} labels for {count} rows")
        labels += [f"{constraint!r}" + (f": {name}" if name else "") for name in named]
        relaxable += [constraint.relaxable] * count
    return labels, np.array(relaxable, dtype=bool)


class StepHooks:
    """The per-step state of tasks and constraints, run before each solve by a controller
    and an MPC alike: every owner of ``items`` with state to carry (:func:`advancers`)
    advanced by the step's dt while it is ``advancing``, then every constraint with
    numeric data (``has_update``) updated at ``q``. ``updating`` is true when
    :meth:`run` has a constraint to update (which reads a checked ``q``)."""

    def __init__(self, items: Sequence[Parametrized], constraints: Sequence[Constraint]) -> None:
        self.advancers = advancers(items)
        self.constraints = [c for c in constraints if c.has_update]
        self.updating = bool(self.constraints)

    def run(self, q: np.ndarray, dt: float) -> None:
        """Advance, then update at ``q`` (an array of the robot's n joint positions)."""
        for owner in self.advancers:
            if owner.advancing:
                owner.advance(dt, self)
        for constraint in self.constraints:
            constraint.update(q)


def _tightest(limits: Iterable[dict[str, np.ndarray]]) -> dict[str, tuple[float, ...]]:
    """The least of each kind of joint limit over the constraints that give one."""
    found: dict[str, list[np.ndarray]] = {}
    for given in limits:
        for kind, values in given.items():
            found.setdefault(kind, []).append(np.asarray(values, dtype=float))
    return {kind: tuple(np.min(np.vstack(values), axis=0).tolist()) for kind, values in found.items()}


def _reduce(op: Callable[[Expr, Expr], Expr], items: list[Expr]) -> Expr:
    result = items[0]
    for item in items[1:]:
        result = op(result, item)
    return result


def _checked(constraint: Constraint, rows: Any, n: int) -> ConstraintRows:
    """``constraint.build``'s result, or a named error when it is not rows of the right sizes."""
    if not isinstance(rows, ConstraintRows):
        raise InvalidInputError(
            f"{constraint!r}: build() must return ConstraintRows, got {type(rows).__name__}"
        )

    def shape(value: Any) -> tuple[int, ...]:
        return tuple(value.shape) if hasattr(value, "shape") else np.shape(value)

    for name in ("lb", "ub"):
        value = getattr(rows, name)
        if value is not None and shape(value) not in ((n,), (n, 1), (), (1,), (1, 1)):
            raise InvalidInputError(
                f"{constraint!r}: {name} must have {n} values (one per joint), got shape {shape(value)}"
            )
    if rows.C is not None:
        size = shape(rows.C)
        if len(size) != 2 or size[1] != n:
            raise InvalidInputError(
                f"{constraint!r}: C must have {n} columns (one per joint), got shape {size}"
            )
        r = size[0]
        for name in ("l", "u"):
            value = getattr(rows, name)
            if value is not None and shape(value) not in ((r,), (r, 1), (), (1,), (1, 1)):
                raise InvalidInputError(
                    f"{constraint!r}: {name} must have {r} values (one per row of C), "
                    f"got shape {shape(value)}"
                )
    return rows


def column(value: Any, size: int, missing: float) -> ca.SX:
    """A bound, or a side of a constraint's rows, as an SX column of ``size``: a scalar
    repeated, None as ``missing``."""
    if value is None:
        return ca.SX(missing * ca.DM.ones(size))
    x = value if isinstance(value, ca.SX) else ca.SX(value)
    if x.numel() == 1 and size != 1:
        return ca.repmat(x, size, 1)
    return ca.reshape(x, size, 1)


def combined_bounds(built: Built, n: int) -> Bounds:
    """The constraints' bounds intersected (an interval emptied by rounding alone becomes
    a point), each constraint's own, and which constraints gave them."""
    lbs: list[Expr] = []
    ubs: list[Expr] = []
    owners = []
    for constraint, rows in built:
        if rows.lb is not None or rows.ub is not None:
            lbs.append(column(rows.lb, n, -np.inf))
            ubs.append(column(rows.ub, n, np.inf))
            owners.append(constraint)
    if not lbs:
        lbs, ubs = [column(None, n, -np.inf)], [column(None, n, np.inf)]
    lb, ub = _reduce(ca.fmax, lbs), _reduce(ca.fmin, ubs)
    ub = ca.fmax(ub, ca.fmin(lb, ub + _ROUNDING))  # a gap of rounding size is a point
    return Bounds(lb, ub, ca.horzcat(*lbs), ca.horzcat(*ubs), owners)


def general_rows(built: Built, n: int, placeholders: bool = True) -> tuple[Expr, Expr, Expr]:
    r"""The constraints' rows :math:`l \le C\dot q \le u` stacked (a scalar side repeated
    over its rows), with a switched-off row for each row a stage or numpy writes later
    (``placeholders``), or without those: the symbolic rows alone."""
    Cs: list[Expr] = []
    ls: list[Expr] = []
    us: list[Expr] = []
    for constraint, rows in built:
        if rows.placeholders:  # written over by the stage or in numpy
            if placeholders:
                Cs.append(ca.DM.zeros(rows.count, n))
                ls.append(-ca.inf * ca.DM.ones(rows.count))
                us.append(ca.inf * ca.DM.ones(rows.count))
            continue
        if rows.C is None:
            continue
        if rows.l is None or rows.u is None:
            raise InvalidInputError(f"{constraint!r} gave rows C without both l and u")
        count = int(rows.C.shape[0])
        Cs.append(rows.C)
        ls.append(column(rows.l, count, -np.inf))
        us.append(column(rows.u, count, np.inf))
    if not Cs:
        return ca.SX(0, n), ca.SX(0, 1), ca.SX(0, 1)
    return ca.vertcat(*Cs), ca.vertcat(*ls), ca.vertcat(*us)
