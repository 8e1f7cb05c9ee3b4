r"""Build phase: every task and constraint composed into ONE compiled CasADi function.

For tasks grouped by priority level :math:`k` the function returns

.. math::
   H_k = \sum_{i\in k} A_i^T W_i A_i + \big(\varepsilon + \textstyle\sum_{i\in k}\lambda_i\big) I,
   \qquad g_k = -\sum_{i\in k} A_i^T W_i b_i

(the QP :math:`\min \tfrac12\dot q^T H_k\dot q + g_k^T\dot q` is the sum of the tasks'
least-squares terms, see :mod:`qpik.tasks.base`), and for every lower level
:math:`k \ge 1` the rows that freeze the levels above it: with
:math:`S_j = W_j^{1/2} A_j` and :math:`M_k = \sum_{j<k} S_j^T S_j / \operatorname{tr}(S_j^T S_j)`,
the factor :math:`R_k` of :math:`M_k = R_k^T R_k` (a Cholesky factorisation that
drops pivots below ``1e-10``: directions the higher levels do not constrain, to
that precision). :math:`R_k \dot q = R_k \dot q^*` holds exactly when
:math:`S_j \dot q = S_j \dot q^*` for all j < k, and its kept rows are linearly
independent even where a task's Jacobian is singular, so a backend never sees an
overdetermined set of equalities. ``keep{k}`` says which rows were kept (1 or 0).

It also returns the bounds :math:`lb = \max_c lb_c`, :math:`ub = \min_c ub_c` over
the constraints (an interval emptied by less than 1e-10 by rounding becomes the
point :math:`lb_j`), their worst gap :math:`\max_j(lb_j - ub_j)` (positive when the
box is empty), each constraint's own bounds (to name conflicts), the general rows
:math:`l \le C\dot q \le u` of the constraints, and the norm of every task's error.

Inputs: ``q`` (n), ``dt`` (1), ``qd_prev`` (n), then one input per task or
constraint with parameters, bound to that object's own parameter array (see
:mod:`qpik.parameters`): ``set_target`` writes where the function reads, in every
problem that uses the task. Adding or removing a task or constraint means building
a new Problem.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from qpik.compiled import CompiledFunction, dense_function
from qpik.constraints.base import Constraint, ConstraintRows
from qpik.context import BuildContext, Expr
from qpik.exceptions import InvalidInputError
from qpik.parameters import Parametrized
from qpik.robot import Robot
from qpik.solvers.base import QP, QPSolver
from qpik.tasks.base import Task, TaskObjective

_ROUNDING = 1e-10  # rad/s: intervals emptied by less than this are rounding, not conflict
_PIVOT = 1e-10  # relative pivot below which a frozen direction is taken as dependent


@dataclass
class Level:
    """One priority level: its tasks, its QP (views of the problem's outputs) and, below
    the top level, the frozen-row factor ``frozen`` (n×n) with ``keep`` (n: 1 for the rows
    kept). ``solver`` is the level's backend workspace, set by the controller; ``kept``
    and ``index`` remember which frozen rows the QP's ``A`` holds."""

    priority: int
    tasks: list[Task]
    qp: QP
    frozen: np.ndarray | None = None
    keep: np.ndarray | None = None
    solver: QPSolver | None = None
    kept: np.ndarray = field(default_factory=lambda: np.zeros(0))
    index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))


@dataclass(frozen=True)
class _Bounds:
    """The constraints' bounds, combined, and the constraints that gave them."""

    lb: Expr
    ub: Expr
    each_lb: Expr  # n × one column per bounding constraint
    each_ub: Expr
    owners: list[Constraint]


class Problem:
    """The compiled per-step QP data of a set of tasks and constraints on one robot.

    After ``trigger()``, read ``levels`` (per priority, highest first), ``lb``, ``ub``,
    ``gap``, ``bounds_lb``/``bounds_ub`` (n × one column per bounding constraint),
    ``errors`` (one norm per task with an error) and ``check`` (not finite iff q is not).
    """

    def __init__(
        self,
        robot: Robot,
        tasks: Sequence[Task],
        constraints: Sequence[Constraint],
        regularization: float = 1e-9,
    ) -> None:
        _check_items(tasks, constraints)
        self.robot, self.tasks, self.constraints = robot, list(tasks), list(constraints)
        n = robot.n
        chain = robot.symbolic
        dt, qd_prev = ca.SX.sym("dt"), ca.SX.sym("qd_prev", n)
        owners = [o for o in (*self.tasks, *self.constraints) if o.parameters]
        symbols = {id(o): o.parameter_symbols(f"p{i}") for i, o in enumerate(owners)}
        base = BuildContext(robot, chain, chain.q, dt, qd_prev, {})

        def context(owner: Parametrized) -> BuildContext:
            return base.with_params(symbols[id(owner)][1] if id(owner) in symbols else {})

        terms = {id(t): t.objective(context(t)) for t in self.tasks}
        constraint_rows = [(c, c.build(context(c))) for c in self.constraints]
        self.priorities = sorted({t.priority for t in self.tasks})
        bounds = _combine_bounds(constraint_rows, n)
        self.bounding = bounds.owners  # constraints with bounds, in column order
        self.row_owners = [c for c, rows in constraint_rows if rows.C is not None]
        C, l, u = _general_rows(constraint_rows, n)
        self.rows = C.shape[0]
        self.error_tasks = [t for t in self.tasks if terms[id(t)].error is not None]
        outputs = self._outputs(terms, bounds, (C, l, u), regularization)
        function = dense_function(
            f"qp_{robot.name}", [chain.q, dt, qd_prev, *(symbols[id(o)][0] for o in owners)], outputs
        )
        self.function = CompiledFunction(
            function, jit=robot.jit, inputs=[None, None, None, *(o.bind() for o in owners)]
        )
        self.q, self.dt, self.qd_prev = self.function.inputs[:3]
        self.trigger = self.function.trigger
        self._read_outputs()
        self.updating = [c for c in self.constraints if c.has_update]

    def _outputs(
        self,
        terms: dict[int, TaskObjective],
        bounds: _Bounds,
        rows: tuple[Expr, Expr, Expr],
        regularization: float,
    ) -> dict[str, Expr]:
        """The named outputs of the compiled function (see the module docstring)."""
        q = self.robot.symbolic.q
        errors = [ca.norm_2(e) for e in (terms[id(t)].error for t in self.error_tasks) if e is not None]
        outputs: dict[str, Expr] = {
            "lb": bounds.lb,
            "ub": bounds.ub,
            "gap": ca.mmax(bounds.lb - bounds.ub),
            "bounds_lb": bounds.each_lb,
            "bounds_ub": bounds.each_ub,
            "check": ca.sum1(q),
            "errors": ca.vertcat(*errors) if errors else ca.SX.zeros(1),
        }
        if self.rows:
            outputs |= dict(zip(("C", "l", "u"), rows, strict=True))
        gram = ca.SX.zeros(q.numel(), q.numel())  # M_k of the levels above
        for k, priority in enumerate(self.priorities):
            level = [terms[id(t)] for t in self.tasks if t.priority == priority]
            H, g, S = _level_terms(level, q.numel(), regularization)
            outputs |= {f"H{k}": H, f"g{k}": g}
            if k:
                outputs |= dict(zip((f"R{k}", f"keep{k}"), _dependent_free_factor(gram), strict=True))
            StS = S.T @ S
            gram = gram + StS / ca.fmax(ca.trace(StS), 1e-300)
        return outputs

    def _read_outputs(self) -> None:
        out = self.function.outputs
        n = self.robot.n
        self.lb, self.ub = out["lb"][:, 0], out["ub"][:, 0]
        self.gap, self.check = out["gap"], out["check"]
        self.bounds_lb, self.bounds_ub = out["bounds_lb"], out["bounds_ub"]
        self.errors = out["errors"][:, 0]
        C, l, u = (
            (out["C"], out["l"][:, 0], out["u"][:, 0])
            if self.rows
            else (np.zeros((0, n)), np.zeros(0), np.zeros(0))
        )
        self.levels: list[Level] = []
        for k, priority in enumerate(self.priorities):
            qp = QP(
                H=out[f"H{k}"],
                g=out[f"g{k}"][:, 0],
                lb=self.lb,
                ub=self.ub,
                C=C,
                l=l,
                u=u,
                A=np.zeros((0, n)),
                b=np.zeros(0),
            )
            tasks = [t for t in self.tasks if t.priority == priority]
            self.levels.append(
                Level(priority, tasks, qp, frozen=out.get(f"R{k}"), keep=out[f"keep{k}"][:, 0] if k else None)
            )

    @property
    def mode(self) -> str:
        """``"compiled"`` or ``"vm"``."""
        return self.function.mode


def _check_items(tasks: Sequence[Task], constraints: Sequence[Constraint]) -> None:
    if not tasks:
        raise InvalidInputError("a problem needs at least one task")
    for task in tasks:
        if not isinstance(task, Task):
            raise InvalidInputError(f"tasks must be qpik tasks, got {task!r}")
    for constraint in constraints:
        if not isinstance(constraint, Constraint):
            raise InvalidInputError(f"constraints must be qpik constraints, got {constraint!r}")
    items = [*tasks, *constraints]
    if len({id(item) for item in items}) != len(items):
        raise InvalidInputError("a task or constraint is listed twice")


def _reduce(op: Callable[[Expr, Expr], Expr], items: list[Expr]) -> Expr:
    result = items[0]
    for item in items[1:]:
        result = op(result, item)
    return result


def _combine_bounds(rows: list[tuple[Constraint, ConstraintRows]], n: int) -> _Bounds:
    unbounded = np.inf * ca.DM.ones(n)
    lbs: list[Expr] = []
    ubs: list[Expr] = []
    owners = []
    for constraint, c in rows:
        if c.lb is not None or c.ub is not None:
            lbs.append(-unbounded if c.lb is None else c.lb)
            ubs.append(unbounded if c.ub is None else c.ub)
            owners.append(constraint)
    if not lbs:
        lbs, ubs = [-unbounded], [unbounded]
    lb, ub = _reduce(ca.fmax, lbs), _reduce(ca.fmin, ubs)
    ub = ca.fmax(ub, ca.fmin(lb, ub + _ROUNDING))  # a gap of rounding size is a point
    return _Bounds(lb, ub, ca.horzcat(*lbs), ca.horzcat(*ubs), owners)


def _general_rows(rows: list[tuple[Constraint, ConstraintRows]], n: int) -> tuple[Expr, Expr, Expr]:
    Cs: list[Expr] = []
    ls: list[Expr | float] = []
    us: list[Expr | float] = []
    for constraint, c in rows:
        if c.C is None:
            continue
        if c.l is None or c.u is None:
            raise InvalidInputError(f"{constraint!r} gave rows C without both l and u")
        Cs.append(c.C)
        ls.append(c.l)
        us.append(c.u)
    if not Cs:
        return ca.SX(0, n), ca.SX(0, 1), ca.SX(0, 1)
    return ca.vertcat(*Cs), ca.vertcat(*ls), ca.vertcat(*us)


def _level_terms(terms: list[TaskObjective], n: int, regularization: float) -> tuple[ca.SX, ca.SX, ca.SX]:
    """H, g and the stacked weighted rows S of one level."""
    H = ca.SX.zeros(n, n)
    g = ca.SX.zeros(n)
    damping = ca.SX(regularization)
    stacked = []
    for term in terms:
        WA = ca.diag(term.weight) @ term.A
        H += term.A.T @ WA
        g -= WA.T @ term.b
        damping += term.damping
        stacked.append(ca.diag(ca.sqrt(term.weight)) @ term.A)
    return H + damping * ca.SX.eye(n), g, ca.vertcat(*stacked)


def _dependent_free_factor(M: ca.SX) -> tuple[ca.SX, ca.SX]:
    r"""Upper-triangular R with :math:`R^T R = M` (M symmetric positive semi-definite), whose
    rows for pivots below ``_PIVOT`` are zero, and the mask of the kept rows: a Cholesky
    factorisation in which a vanishing pivot zeroes its column (for a PSD matrix a zero
    pivot means a zero column of the remaining Schur complement)."""
    n = M.shape[0]
    L = ca.SX.zeros(n, n)
    keep = []
    for j in range(n):
        pivot = M[j, j] - ca.sumsqr(L[j, :j]) if j else M[j, j]
        kept = pivot > _PIVOT
        root = ca.if_else(kept, ca.sqrt(ca.fmax(pivot, _PIVOT)), 1.0)
        for i in range(j + 1, n):
            value = M[i, j] - (ca.dot(L[i, :j].T, L[j, :j].T) if j else 0.0)
            L[i, j] = ca.if_else(kept, value / root, 0.0)
        L[j, j] = ca.if_else(kept, root, 0.0)
        keep.append(ca.if_else(kept, 1.0, 0.0))
    return L.T, ca.vertcat(*keep)
