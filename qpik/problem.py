r"""Build phase: every task and constraint composed into ONE compiled CasADi function.

For tasks grouped by priority level :math:`k` the function returns

.. math::
   H_k = \sum_{i\in k} A_i^T W_i A_i + \big(\varepsilon + \textstyle\sum_{i\in k}\lambda_i
   + \sum_{j<k}\Lambda_j\big) I,
   \qquad g_k = -\sum_{i\in k} A_i^T W_i b_i

(the QP :math:`\min \tfrac12\dot q^T H_k\dot q + g_k^T\dot q` is the sum of the tasks'
least-squares terms, see :mod:`qpik.tasks.base`; :math:`\Lambda_j` is the damping of the
tasks of level j, :math:`\lambda_i` summed over them: a level inherits the
Levenberg–Marquardt damping of the levels above, so that while they are far from their
goal, as at an unreachable target, it acts only as gently as they do; without it the
Panda's posture at priority 1 drove its null space at the joints' full 2.2 rad/s,
reversing ~700 times a second, under a frame task 3 m out of reach), and for every lower level
:math:`k \ge 1` the rows that freeze the levels above it: with
:math:`S_j = W_j^{1/2} A_j`, an orthonormal basis :math:`Z_k` of the row space of the
stacked :math:`S_j, j < k` (modified Gram–Schmidt, dropping every row whose
remainder :math:`r_i` is below ``1e-3`` of its own norm: a direction the rows before it
fix nearly or wholly). :math:`Z_k \dot q = Z_k \dot q^*` holds exactly when
:math:`S_j \dot q = S_j \dot q^*` for all j < k, and its kept rows are orthonormal even
where a task's Jacobian is singular, so a backend never sees a dependent (or badly
conditioned) set of equalities. ``independent{k}`` marks the kept rows (1 or 0) and
``independent_mask{k}`` sums :math:`2^i` over them, so a change of rank is one comparison.

A dropped row is not let go at once: it is held by the penalty
:math:`\tfrac12(\dot q - \dot q^*)^T P_k (\dot q - \dot q^*)`,

.. math::
   P_k = \kappa\,\frac{\operatorname{tr} H_k}{n} \sum_{i\ \text{dropped}}
   \frac{r_i r_i^T}{10^{-6}\,\|S_i\|^2}, \qquad \kappa = 10^4,

as stiff as :math:`\kappa` times the level's own curvature where the row was just
dropped and fading with :math:`\|r_i\|^2` to nothing for a row that truly depends on
the others. ``held{k}`` is :math:`P_k`, already added to ``H{k}``; the step subtracts
:math:`P_k \dot q^*` from ``g{k}``. So the freedom a lower level gets grows continuously
as a higher task nears a singularity, instead of a whole direction appearing when a
remainder crosses the threshold: near the stretched-out pose of a target out of reach
that switch, once per few dozen steps, kicked the Panda's posture at priority 1 into
0.03 rad/s bursts that never died out.

It also returns the bounds :math:`lb = \max_c lb_c`, :math:`ub = \min_c ub_c` over
the constraints (an interval emptied by less than 1e-10 by rounding becomes the
point :math:`lb_j`), their worst gap :math:`\max_j(lb_j - ub_j)` (positive when the
box is empty), each constraint's own bounds (to name conflicts), the general rows
:math:`l \le C\dot q \le u` of the constraints, and the norm of every task's error.

Inputs: ``q`` (n), ``dt`` (1), ``qd_prev`` (n), then one input per task or
constraint with parameters (and per part of theirs, such as an obstacle), bound to
that object's own parameter array (see
:mod:`qpik.parameters`): ``set_target`` writes where the function reads, in every
problem that uses the task. Adding or removing a task or constraint means building
a new Problem. The terms and rows come from :mod:`qpik.assembly`, which the MPC's
stage model builds from too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from qpik.active_rows import SPARSE, ActiveRows
from qpik.assembly import (
    Bounds,
    Built,
    RowBlock,
    StepHooks,
    SymbolicInputs,
    check_items,
    combined_bounds,
    general_rows,
    row_blocks,
    row_labels,
)
from qpik.compiled import CompiledFunction, dense_function
from qpik.constraints.base import Constraint, NumericRows
from qpik.context import Expr
from qpik.robot import Robot
from qpik.solvers.base import QP, QPSolver
from qpik.tasks.base import Task, TaskObjective

_DEPENDENT = 1e-6  # squared relative remainder below which a frozen row is dropped (and held)
_HOLD = 1e4  # a just-dropped row's stiffness over the level's mean curvature (module docstring)


@dataclass
class Level:
    r"""One priority level: its tasks, its QP (views of the problem's outputs) and, below
    the top level, the frozen rows ``frozen`` (m×n, orthonormal or zero), ``independent``
    (m: 1.0 for each row the rows before it leave independent, else 0.0) and
    ``independent_mask`` (1 value: :math:`\sum_i 2^i` over those rows, an integer held
    exactly up to 52 rows), ``held`` (n×n: the penalty :math:`P_k` on the dropped rows,
    zero while none is), ``compiled_g`` (the compiled :math:`g_k`) and ``held_g`` (n: the
    QP's g while a row is dropped, :math:`g_k - P_k \dot q^*`). ``solver`` is the level's
    backend workspace, set by the controller; ``held_mask`` (the ``independent_mask`` the
    QP was last sized for, -1 before the first) and ``held_rows`` (their indices) say
    which frozen rows the QP's ``A`` holds."""

    priority: int
    tasks: list[Task]
    qp: QP
    frozen: np.ndarray | None = None
    independent: np.ndarray | None = None
    independent_mask: np.ndarray | None = None
    held: np.ndarray | None = None
    compiled_g: np.ndarray | None = None
    held_g: np.ndarray | None = None
    solver: QPSolver | None = None
    held_mask: int = -1
    held_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))


class Problem:
    """The compiled per-step QP data of a set of tasks and constraints on one robot.

    After ``trigger()``, read ``levels`` (per priority, highest first), ``lb``, ``ub``,
    ``gap``, ``bounds_lb``/``bounds_ub`` (n × one column per constraint of
    ``bound_owners``), ``errors`` (one norm per task with an error) and ``input_sum``
    (not finite iff q or a parameter is not).
    """

    def __init__(
        self,
        robot: Robot,
        tasks: Sequence[Task],
        constraints: Sequence[Constraint],
        regularization: float = 1e-9,
    ) -> None:
        check_items(tasks, constraints)
        self.robot, self.tasks, self.constraints = robot, list(tasks), list(constraints)
        inputs = SymbolicInputs(robot, [*self.tasks, *self.constraints], self.constraints)
        objectives = dict(zip(map(id, self.tasks), inputs.objectives(self.tasks), strict=True))
        built = inputs.rows(self.constraints)
        self.owners = inputs.owners
        self.priorities = sorted({t.priority for t in self.tasks})
        bounds = combined_bounds(built, robot.n)
        self.bound_owners = bounds.owners  # constraints with bounds, in column order
        self.row_owners = [c for c, rows in built if rows.count]
        general = general_rows(built, robot.n)
        self.rows = general[0].shape[0]
        self.row_labels, self.relaxable = row_labels(built)
        self.error_tasks = [t for t in self.tasks if objectives[id(t)].error is not None]
        self.error_part_names = [(t, name) for t in self.error_tasks for name in t.error_parts()]
        for item in (*self.tasks, *self.constraints):  # built: their fixed settings are read now
            for owner in (item, *item.parts()):
                owner.bind()
        self.function = self._compile(inputs, objectives, bounds, general, built, regularization)
        self.q, self.dt, self.qd_prev = self.function.inputs[:3]
        out = self.function.outputs
        self.lb, self.ub, self.gap = out["lb"][:, 0], out["ub"][:, 0], out["gap"]
        self.bounds_lb, self.bounds_ub = out["bounds_lb"], out["bounds_ub"]
        self.input_sum = out["input_sum"]
        self.errors, self.error_parts = out["errors"][:, 0], out["error_parts"][:, 0]
        self.active = _active_rows(out, self.rows, robot.n, built)
        self.levels = self._levels()
        # each row's hard lower bound where a stage tells it apart from its demand (NaN: the
        # row's l is hard throughout), for the controller's softening; the stages write it
        self.floor = np.full(self.rows, np.nan)
        self.stages = self._bind_stages(built)
        self.numeric: list[tuple[NumericRows, slice]] = [
            (b.source.numeric, b.rows)
            for b in row_blocks(built)
            if b.kind == "numeric" and b.source.numeric is not None
        ]
        self.numeric_contact = np.zeros(1)  # 1.0 while the numpy rows read qd_prev (pairs in contact)
        # each stage's count of pairs in contact, and the numpy rows' flag: while one is
        # nonzero, those rows read qd_prev, so a new command has them evaluated again
        self.contacts = [s.outputs["contact"] for s in self.stages if "contact" in s.outputs]
        self.contacts += [self.numeric_contact] if self.numeric else []
        self._wire_triggers()
        self.hooks = StepHooks((*self.tasks, *self.constraints), self.constraints)

    def _wire_triggers(self) -> None:
        """What :meth:`trigger` runs: the compiled function, the staged rows, the numeric
        rows and the packing of the active rows, in that order, and ``pieces``, the compiled
        calls alone when nothing runs between them (what the one native step calls,
        :mod:`qpik.native_step`; None with numpy rows)."""
        self._triggers = [self.function.trigger, *(stage.trigger for stage in self.stages)]
        # the compiled packing runs with the other compiled calls, unless numpy rows follow them
        self._packed_in_loop: ActiveRows | None = None
        if self.active is not None and self.active.pack is not None and not self.numeric:
            self._packed_in_loop = self.active
            self._triggers.append(self.active.pack)
        self.pieces: list[CompiledFunction] | None = None
        if not self.numeric and (self.active is None or self._packed_in_loop is not None):
            packed = [] if self._packed_in_loop is None else [self._packed_in_loop.packed]
            self.pieces = [self.function, *self.stages, *(p for p in packed if p is not None)]
        after_call = self.stages or self.numeric or self.active
        self.trigger = self._trigger_all if after_call else self.function.trigger

    def _compile(
        self,
        inputs: SymbolicInputs,
        objectives: dict[int, TaskObjective],
        bounds: Bounds,
        general: tuple[Expr, Expr, Expr],
        built: Built,
        regularization: float,
    ) -> CompiledFunction:
        """The problem's one compiled function, its parameter inputs bound to the owners'
        arrays."""
        outputs = self._outputs(objectives, bounds, general, regularization, inputs.parameters)
        for block in row_blocks(built):  # what split stages read from this function
            staged = block.source.stage
            if block.kind == "staged" and staged is not None and staged.split is not None:
                owned = [inputs.symbol(o) for o in staged.owners]
                outputs[_prelude(block)] = staged.split[0].call([inputs.q, *owned])[0]
        arguments = [inputs.q, inputs.dt, inputs.qd_prev, *inputs.parameters]
        function = dense_function(f"qp_{self.robot.name}", arguments, outputs)
        arrays = [o.bind() for o in inputs.owners]
        return CompiledFunction(function, jit=self.robot.jit, inputs=[None, None, None, *arrays])

    def _bind_stages(self, built: Built) -> list[CompiledFunction]:
        """Compile each constraint's staged rows, writing over its block of C, l and u (and
        of ``floor``)."""
        out = self.function.outputs
        stages = []
        for block in row_blocks(built):
            staged = block.source.stage
            if block.kind != "staged" or staged is None:
                continue
            rows = block.rows
            arrays: list[np.ndarray | None] = [o.bind() for o in staged.owners]
            bound = {"C": out["C"][rows], "l": out["l"][rows], "u": out["u"][rows], "floor": self.floor[rows]}
            function = staged.function
            targets = [bound.get(function.name_out(i)) for i in range(function.n_out())]
            if staged.split is not None:
                function = staged.split[1]
                arrays.append(out[_prelude(block)].reshape(-1))
            stage = CompiledFunction(
                function,
                jit=self.robot.jit,
                inputs=[self.q, self.dt, self.qd_prev, *arrays],
                outputs=targets,
                native=staged.native,
            )
            stages.append(stage)
        return stages

    def select_rows(self) -> None:
        """Pack the active general rows for the QPs again (``trigger`` packs them; see
        :mod:`qpik.active_rows`)."""
        active = self.active
        if active is not None and active.select():
            self._resized(active)

    def _resized(self, active: ActiveRows) -> None:
        """A grown buffer gives every level a QP of the new size."""
        for level in self.levels:
            level.qp = replace(level.qp, C=active.C, l=active.l, u=active.u)

    def qp_rows(self) -> np.ndarray:
        """Which general rows of the problem the QPs' rows are, in order."""
        return np.arange(self.rows) if self.active is None else self.active.index

    def restage(self) -> None:
        """Run the staged rows again (after a change of ``qd_prev``), keeping for every row
        the higher of the old and new lower bounds and the lower of the upper ones, and
        pack the rows again."""
        out = self.function.outputs
        l, u = out["l"][:, 0], out["u"][:, 0]
        before_l, before_u = l.copy(), u.copy()
        for stage in self.stages:
            stage.trigger()
        self._fill_numeric()
        np.maximum(l, before_l, out=l)
        np.minimum(u, before_u, out=u)
        self.select_rows()

    def _trigger_all(self) -> None:
        for trigger in self._triggers:
            trigger()
        active = self._packed_in_loop
        if active is not None:
            if active.count[0] > active.capacity and active.settle():
                self._resized(active)
            return
        if self.numeric:
            self._fill_numeric()
        self.select_rows()

    def _fill_numeric(self) -> None:
        out = self.function.outputs
        q, dt, qd = self.q, float(self.dt[0]), self.qd_prev
        touching = False
        for rows, block in self.numeric:
            touching |= rows.fill(q, dt, qd, out["C"][block], out["l"][block, 0], out["u"][block, 0])
        self.numeric_contact[0] = float(touching)

    def _outputs(
        self,
        objectives: dict[int, TaskObjective],
        bounds: Bounds,
        general: tuple[Expr, Expr, Expr],
        regularization: float,
        parameters: Sequence[ca.SX],
    ) -> dict[str, Expr]:
        """The named outputs of the compiled function (see the module docstring)."""
        q = self.robot.symbolic.q
        outputs: dict[str, Expr] = {
            "lb": bounds.lb,
            "ub": bounds.ub,
            "gap": ca.mmax(bounds.lb - bounds.ub),
            "bounds_lb": bounds.each_lb,
            "bounds_ub": bounds.each_ub,
            # every parameter is finite when declared or set; only a write into a live view
            # can bring a NaN or an inf, which this sum then shows
            "input_sum": ca.sum1(ca.vertcat(q, *parameters)),
            **self._error_outputs(objectives),
        }
        if self.rows:
            outputs |= dict(zip(("C", "l", "u"), general, strict=True))
        above: list[ca.SX] = []  # S_j of the levels above
        inherited = ca.SX(0.0)  # the damping of the levels above
        for k, priority in enumerate(self.priorities):
            level = [objectives[id(t)] for t in self.tasks if t.priority == priority]
            H, g, S, damping = _level_terms(level, q.numel(), regularization)
            H += inherited * ca.SX.eye(q.numel())
            outputs |= {f"H{k}": H, f"g{k}": g}
            inherited += damping
            if k:
                Z, independent, dropped = orthonormal_rows(ca.vertcat(*above))
                mask = ca.dot(independent, ca.DM([2.0**i for i in range(independent.numel())]))
                held = _HOLD * ca.trace(H) / q.numel() * dropped
                outputs |= {f"H{k}": H + held, f"held{k}": held}
                outputs |= {f"Z{k}": Z, f"independent{k}": independent, f"independent_mask{k}": mask}
            above.append(S)
        return outputs

    def _error_outputs(self, objectives: dict[int, TaskObjective]) -> dict[str, Expr]:
        """The norm of each task's error, and of each named part of it (a pose task's
        position and orientation), over the rows of nonzero weight (a row of weight 0 is
        not asked for)."""
        weighted = [(objectives[id(t)].weight, objectives[id(t)].error) for t in self.error_tasks]
        asked = [ca.if_else(w > 0, e, 0.0) for w, e in weighted if e is not None]
        errors = [ca.norm_2(e) for e in asked]
        parts = [
            ca.norm_2(e[s])
            for t, e in zip(self.error_tasks, asked, strict=True)
            for s in t.error_parts().values()
        ]
        return {
            "errors": ca.vertcat(*errors) if errors else ca.SX.zeros(1),
            "error_parts": ca.vertcat(*parts) if parts else ca.SX.zeros(1),
        }

    def _levels(self) -> list[Level]:
        """One level per priority, its QP reading the compiled outputs (and the packed rows)."""
        out, n = self.function.outputs, self.robot.n
        if self.active is not None:
            C, l, u = self.active.C, self.active.l, self.active.u
        elif self.rows:
            C, l, u = out["C"], out["l"][:, 0], out["u"][:, 0]
        else:
            C, l, u = np.zeros((0, n)), np.zeros(0), np.zeros(0)
        levels = []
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
            level = Level(priority, tasks, qp)
            if k:
                level.frozen, level.independent = out[f"Z{k}"], out[f"independent{k}"][:, 0]
                level.independent_mask = out[f"independent_mask{k}"][0]
                level.held, level.compiled_g, level.held_g = out[f"held{k}"], qp.g, np.empty(n)
            levels.append(level)
        return levels

    @property
    def mode(self) -> str:
        """``"compiled"`` or ``"vm"``."""
        return self.function.mode


def _prelude(block: RowBlock) -> str:
    """The name of the output a split stage's second half reads (its first half's result)."""
    return f"prelude{block.rows.start}"


def _active_rows(out: dict[str, np.ndarray], count: int, n: int, built: Built) -> ActiveRows | None:
    """The packing of the ``count`` general rows in the compiled outputs ``out``, when
    there are more than :data:`~qpik.active_rows.SPARSE`; the rows of a constraint that
    bounds how many of its rows reach the QP (``ConstraintRows.limit``) are packed within
    the sum of those bounds."""
    if count <= SPARSE:
        return None
    limited = np.concatenate([np.full(rows.count, rows.limit is not None) for _, rows in built])
    limits = [rows.limit for _, rows in built if rows.limit is not None]
    return ActiveRows(out["C"], out["l"][:, 0], out["u"][:, 0], limited, sum(limits) if limits else None)


def _level_terms(
    terms: list[TaskObjective], n: int, regularization: float
) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """H, g, the stacked weighted rows S and the tasks' damping of one level."""
    H = ca.SX.zeros(n, n)
    g = ca.SX.zeros(n)
    damping = ca.SX(regularization)
    stacked = []
    for term in terms:
        AtWA, AtWb = term.normal_terms(term.b)
        H += AtWA
        g -= AtWb
        damping += term.damping
        stacked.append(ca.diag(ca.sqrt(term.weight)) @ term.A)
    return H + damping * ca.SX.eye(n), g, ca.vertcat(*stacked), damping - regularization


def orthonormal_rows(S: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    r"""Rows Z (m×n) spanning the row space of S by modified Gram–Schmidt, the mask of the
    kept rows, and the dropped rows' weights :math:`\sum_i r_i r_i^T / (10^{-6}\|S_i\|^2)`
    (n×n, see the module docstring). Each row of Z is either a unit vector orthogonal to
    the kept rows before it or, when its remainder :math:`r_i` is below :math:`10^{-3}`
    of its own norm, zero. Dropping rows that nearly depend on the others bounds the
    condition number of the kept set by about 1e3, well inside the orthogonality
    modified Gram–Schmidt keeps."""
    m, n = S.shape
    rows: list[ca.SX] = []
    keep = []
    scaled = []  # each dropped row's remainder over sqrt(1e-6) of its norm, else zero
    for i in range(m):
        v = S[i, :]
        for u in rows:
            v = v - ca.dot(u, v) * u
        remainder, size = ca.sumsqr(v), ca.sumsqr(S[i, :])
        independent = remainder > _DEPENDENT * size
        u = ca.if_else(independent, v / ca.sqrt(ca.fmax(remainder, 1e-300)), ca.SX.zeros(1, n))
        rows.append(u)
        keep.append(ca.if_else(independent, 1.0, 0.0))
        scaled.append(
            ca.if_else(independent, ca.SX.zeros(1, n), v / ca.sqrt(ca.fmax(_DEPENDENT * size, 1e-300)))
        )
    R = ca.vertcat(*scaled)
    dropped = ca.SX.zeros(n, n)  # R^T R, each entry once (half the work of the product)
    for i in range(n):
        for j in range(i, n):
            dropped[i, j] = dropped[j, i] = ca.dot(R[:, i], R[:, j])
    return ca.vertcat(*rows), ca.vertcat(*keep), dropped
