r"""Step phase: ``Controller.step(q, dt)`` → joint rates, one compiled call and one solve per level.

Strict priorities are solved as a cascade of QPs (lexicographic optimisation): level
0 is solved alone; level k is then solved with the extra equality rows
:math:`Z_k \dot q = Z_k \dot q^*`, where :math:`\dot q^*` is the previous level's solution
and :math:`Z_k` an orthonormal basis of the higher levels' weighted rows
:math:`S_j = W_j^{1/2}A_j` (see :mod:`qpik.problem`). Those rows keep every higher
level's least-squares residual at its optimum, so a lower level acts only in what the
higher ones leave free (their null space, within the constraints). When they leave
nothing free (six independent rows on a six-joint arm), the level is not solved at
all. With one priority level this is a single weighted QP.

Infeasibility: the bounds of all constraints are intersected; if some joint's
interval is empty, ``on_infeasible="raise"`` (default) raises
:class:`~qpik.InfeasibleError` naming the constraints and the joint, while
``on_infeasible="relax"`` intersects the bounds of the hard constraints first
(:class:`~qpik.constraints.JointPositionLimits`: a joint is never commanded past
its limits), then the others in the order they were given, and where a bound would
empty a joint's interval, keeps the rate of the interval nearest to it, or where a
constraint's own bounds conflict, the rate nearest to the last command (a joint that
cannot brake in time before its limit brakes as hard as the position limit needs, and
otherwise as its acceleration limit allows, no harder). A returned q̇ always satisfies
the bounds it was solved with: a backend's tolerance-sized overshoot is projected
back onto them.

Backend failures: whatever a backend raises or returns arrives as
:class:`~qpik.SolverError` or :class:`~qpik.InfeasibleError`, and the backend's
workspace is rebuilt at the next step. A lower level's QP is feasible by
construction (the higher level's q̇* satisfies it), so a failure there is the
backend tripping on degeneracy: the controller keeps q̇* for that level and the ones
below, and says so in ``last.status``. A failure at the top level is raised.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import casadi as ca
import numpy as np

from qpik._checks import joint_vector, positive, take_turn, vector_fast
from qpik.active_rows import row_range
from qpik.collision.shortfall import Shortfall
from qpik.compiled import CompiledFunction, dense_function
from qpik.constraints.base import Constraint
from qpik.exceptions import InfeasibleError, InvalidInputError, SolverError
from qpik.native_step import BOUND_TOL2, DONE, RANK, SAME_COMMAND, NativeStep, drives_daqp
from qpik.problem import Level, Problem
from qpik.robot import Robot
from qpik.solvers import make_solver
from qpik.tasks.base import Task

OnInfeasible = Literal["raise", "relax"]
_SECOND_ORDER_PASSES = 3  # re-solves of a step whose staged rows read a different command


@dataclass(slots=True)
class StepInfo:
    """What happened in one step. ``controller.last`` gives a new one each time it is read,
    holding its own copies (``errors`` included), so a log of them keeps every step's
    values.

    Attributes:
        status (str): the backend's status (of the last level solved).
        iterations (int): the backends' iterations, summed over the levels.
        solve_time (float): the backends' solve time, s, summed over the levels.
        levels (int): the priority levels solved.
        relaxed (bool): bounds or rows were relaxed to admit a solution.
        softened (bool): rows' demands above their hard floors were cut to what the joints
            admit.
        errors (numpy.ndarray): each error task's ‖e‖ at the start of the step (m or rad,
            as its rows), in the order of ``tasks``.
        parts (numpy.ndarray): ‖e‖ of each named part (see :attr:`error_parts`).
        part_names (tuple): ``(task, part name)`` of each entry of ``parts``.
        tasks (tuple[Task, ...]): the error tasks, in the order of ``errors``.
    """

    status: str = "not run"
    iterations: int = 0
    solve_time: float = 0.0  # s, summed over levels, as the backends report it
    levels: int = 0
    relaxed: bool = False
    softened: bool = False  # rows' demands above their hard floors cut to what the joints admit
    errors: np.ndarray = field(default_factory=lambda: np.zeros(0))  # each error task's ‖e‖
    parts: np.ndarray = field(default_factory=lambda: np.zeros(0))  # ‖e‖ of each named part
    part_names: tuple[tuple[Task, str], ...] = ()
    tasks: tuple[Task, ...] = ()

    @property
    def error_parts(self) -> dict[Task, dict[str, float]]:
        """The norm of each named part of the tasks' errors (:meth:`Task.error_parts`), such as a
        pose task's ``{"position": m, "orientation": rad}``, over its rows of nonzero weight."""
        found: dict[Task, dict[str, float]] = {}
        for (task, name), value in zip(self.part_names, self.parts, strict=False):
            found.setdefault(task, {})[name] = float(value)
        return found

    @property
    def task_errors(self) -> dict[Task, float]:
        """The norm of each task's error at the start of the step."""
        return dict(zip(self.tasks, map(float, self.errors), strict=True))


class Controller:
    """Joint-rate controller: tasks and constraints → one QP (or a cascade) per step.

    The problem is built once, here (:mod:`qpik.problem`); :meth:`step` evaluates it and
    solves it. With tasks at one priority it is one weighted QP; with several, a strict
    hierarchy: each level is solved in what the higher levels leave free.

    Args:
        robot: the robot.
        tasks: the tasks (at least one).
        constraints: the constraints, acting at every priority level.
        solver: the QP backend, ``"daqp"``, ``"proxsuite"``, ``"osqp"``, ``"qpoases"``,
            ``"qpsolvers:<name>"`` or a registered one (:mod:`qpik.solvers`).
        on_infeasible: ``"raise"`` (:class:`~qpik.InfeasibleError` when no q̇ satisfies
            every constraint) or ``"relax"`` (where bounds empty a joint's interval, keep the
            rate nearest to each, position limits first; widen the rows of relaxable
            constraints to admit the command nearest to meeting them).
        regularization: ε > 0, the weight of ε‖q̇‖² added to every level's QP.

    Raises:
        InvalidInputError: a bad ``on_infeasible`` or ``regularization``, no task, or a task or
            constraint that does not build on this robot.
        FrameNotFoundError: a task or constraint names a frame the robot lacks.
    """

    def __init__(
        self,
        robot: Robot,
        tasks: Iterable[Task],
        constraints: Iterable[Constraint] = (),
        solver: str = "daqp",
        on_infeasible: OnInfeasible = "raise",
        regularization: float = 1e-9,
    ) -> None:
        if on_infeasible not in ("raise", "relax"):
            raise InvalidInputError(f"on_infeasible must be 'raise' or 'relax', got {on_infeasible!r}")
        self.robot = robot
        self.on_infeasible = on_infeasible
        self._regularization = positive(regularization, "regularization")
        self._tasks = list(tasks)
        self._constraints = list(constraints)
        self._solver_name = solver
        self._shape = (robot.n,)
        self._idle = [True]  # the step's token: taken by a step, so that two never overlap
        self._rebuild()

    # -- composition --------------------------------------------------------------------------

    @property
    def tasks(self) -> tuple[Task, ...]:
        """The tasks, in the order given."""
        return tuple(self._tasks)

    @property
    def constraints(self) -> tuple[Constraint, ...]:
        """The constraints, in the order given."""
        return tuple(self._constraints)

    def add_task(self, task: Task) -> None:
        """Add a task (rebuilds the problem; on failure the controller keeps its old one).

        Args:
            task: the task.
        """
        self._compose([*self._tasks, task], self._constraints)

    def remove_task(self, task: Task) -> None:
        """Remove a task (rebuilds the problem); other controllers using it are unaffected.

        Args:
            task: one of this controller's tasks.

        Raises:
            InvalidInputError: it is not one of them.
        """
        self._compose(_without(self._tasks, task), self._constraints)

    def add_constraint(self, constraint: Constraint) -> None:
        """Add a constraint (rebuilds the problem; on failure the controller keeps its old one).

        Args:
            constraint: the constraint.
        """
        self._compose(self._tasks, [*self._constraints, constraint])

    def remove_constraint(self, constraint: Constraint) -> None:
        """Remove a constraint (rebuilds the problem).

        Args:
            constraint: one of this controller's constraints.

        Raises:
            InvalidInputError: it is not one of them.
        """
        self._compose(self._tasks, _without(self._constraints, constraint))

    def _compose(self, tasks: list[Task], constraints: list[Constraint]) -> None:
        """Rebuild with new lists; on failure the controller keeps its old problem."""
        previous = self._tasks, self._constraints
        self._tasks, self._constraints = tasks, constraints
        try:
            self._rebuild()
        except Exception:
            self._tasks, self._constraints = previous
            raise

    @property
    def solver(self) -> str:
        """The backend's name; writing another swaps the backend (the problem is kept)."""
        return self._solver_name

    @solver.setter
    def solver(self, name: str) -> None:
        """Swap the backend; the problem is kept, fresh workspaces are made."""
        solvers = [make_solver(name) for _ in self.problem.levels]
        for level, solver in zip(self.problem.levels, solvers, strict=True):
            level.solver = solver
        self._solver_name = name
        self._native_ready = self._fast_ready = False  # until a step has set up the new workspaces
        self._aim_native(getattr(self, "_native", None), solvers[0])  # (None while it is built)

    @property
    def regularization(self) -> float:
        """ε, the weight of ε‖q̇‖² in every level's QP; writing another builds the problem
        again (the last command is kept), so that it holds from the next step."""
        return self._regularization

    @regularization.setter
    def regularization(self, value: float) -> None:
        self._regularization = positive(value, "regularization")
        self._rebuild()

    @property
    def last(self) -> StepInfo:
        """What happened in the last step, as a copy that later steps leave alone."""
        info = replace(self._info, errors=self._info.errors.copy(), parts=self._info.parts.copy())
        if self.last_native:
            assert self._native is not None
            self._native_figures(info, self._native.report)
        elif info.levels == 1 and self._top_solved:  # its backend's figures, read here, not every step
            solver = self.problem.levels[0].solver
            assert solver is not None
            info.status, info.iterations, info.solve_time = (
                solver.status,
                solver.iterations,
                solver.solve_time,
            )
        return info

    @property
    def native(self) -> bool:
        """Whether steps can run as one native call (:mod:`qpik.native_step`: a C compiler,
        every piece of the problem compiled, DAQP); the last step did when ``last_native``."""
        return self._native is not None and self._native.whole

    @property
    def last_native(self) -> bool:
        """Whether the last step ran as one native call."""
        return self._native is not None and bool(self._native.outcome[0])

    def _native_figures(self, info: StepInfo, report: np.ndarray) -> None:
        """``last`` of a native step (:mod:`qpik.native_step`): every level solved was
        optimal, nothing was relaxed; ``report`` holds the iterations, the solve time and the
        first level that had no freedom left (0: none)."""
        info.relaxed = info.softened = False
        info.levels = self._level_count
        info.status = "optimal"
        if report[2]:
            info.status += f"; level {int(report[2])} has no freedom left"
        if info.levels == 1:  # the backend's figures, when it solved (not the minimiser alone)
            solver = self.problem.levels[0].solver
            assert solver is not None
            ran = report[0] > 0.0 or report[1] > 0.0
            info.iterations, info.solve_time = (solver.iterations, solver.solve_time) if ran else (0, 0.0)
        else:
            info.iterations, info.solve_time = int(report[0]), float(report[1])

    def reset(self) -> None:
        """Forget the previous command (acceleration limits start from rest again)."""
        self.problem.qd_prev[...] = 0.0

    def _rebuild(self) -> None:
        previous = getattr(self, "problem", None)
        self.problem = Problem(self.robot, self._tasks, self._constraints, self.regularization)
        if previous is not None:  # the last command is the problem's qd_prev input buffer
            self.problem.qd_prev[...] = previous.qd_prev
        self.solver = self._solver_name
        self._dt = math.nan
        self._unready = [t for t in self._tasks if not t.ready]
        self._error_tasks = tuple(self.problem.error_tasks)
        self._info = StepInfo(  # rewritten every step
            errors=self.problem.errors,
            tasks=self._error_tasks,
            parts=self.problem.error_parts,
            part_names=tuple(self.problem.error_part_names),
        )
        self._projection = projection = _BoundsProjection(self.problem)
        self._shortfall = Shortfall()  # what a relaxed step admits
        self._overshoot, self._inside = projection.overshoot, projection.inside  # of each level solved
        self._contacts = bool(self.problem.contacts)  # rows that may read another command
        self._levels, self._level_count = self.problem.levels, len(self.problem.levels)
        # the whole step in one native call, once a Python step has set up DAQP's workspaces;
        # called from Python as an extension function (checks in C) when nothing per step
        # is Python's (the hooks: obstacles to advance, numeric constraints to update)
        self._native = native = NativeStep.of(self.problem)
        hooks = self.problem.hooks
        self._hooks = hooks if hooks.advancers or hooks.constraints else None  # (None: nothing to run)
        python_call = None if native is None or self._hooks is not None else native.python_call
        self._fast, self._fast_block = python_call, 0 if native is None else native.python_block
        self._native_ready = self._fast_ready = False
        self._aim_native(native, self.problem.levels[0].solver)
        self._top_solved = True  # the last top level's answer was its backend's

    def _aim_native(self, native: NativeStep | None, top: Any) -> None:
        """Where the native step may run with ``top`` the top level's backend (``_aims``),
        and whether the Python step takes the top level's minimiser from its C first
        (``_top_kernel``: a DAQP top level, so that both steps agree bit for bit)."""
        self._aims = native is not None and native.may_run(top)
        self._top_kernel = native if native is not None and drives_daqp(top) else None

    # -- the step -----------------------------------------------------------------------------

    def step(self, q: Any, dt: float) -> np.ndarray:
        """Joint rates q̇ (rad/s or m/s) for the state ``q`` and a step of ``dt`` seconds.

        One step at a time: a call from another thread while a step runs raises
        :class:`~qpik.ConcurrentUseError` at once and changes nothing.

        Args:
            q: the current joint positions, shape ``(n,)`` (rad or m).
            dt: the step, s (> 0).

        Returns:
            numpy.ndarray: q̇, shape ``(n,)``, finite and within the joint bounds.

        Raises:
            InvalidInputError: ``q`` has the wrong shape or is not finite, ``dt`` is not
                positive, or a task needs a target that was never set.
            InfeasibleError: no q̇ satisfies the constraints (naming the rows that conflict).
            SolverError: the backend failed.
            ConcurrentUseError: another thread's step on this controller is running.
        """
        if self._fast_ready:  # the checks and the step in C, when q and dt are of the usual kind
            qd = self._fast(self._fast_block, self._idle, q, dt)  # type: ignore[misc]
            if qd is not None:
                if not isinstance(qd, int):
                    return qd
                try:  # stopped for Python to go on from, the token already taken for this call
                    return self._step(q, dt, qd)
                finally:
                    self._idle.append(True)
        try:
            self._idle.pop()
        except IndexError:  # another thread's step holds the token: raises (or takes it, ended)
            take_turn(self._idle, "a Controller")
        try:
            return self._step(q, dt)
        finally:
            self._idle.append(True)

    def _step(self, q: Any, dt: float, handed: int = 0) -> np.ndarray:
        """The step in one native call (:mod:`qpik.native_step`) when it is ready and handles
        this one, else in Python (:meth:`_python_step`), which then readies the native call;
        after the extension function's call (:meth:`step`) stopped with the status
        ``handed`` (q written and the problem evaluated), it goes on from there."""
        native, resume = self._native, 0
        if self._native_ready:
            assert native is not None
            status = handed  # 0: nothing read yet
            if not status:
                q = self._write_inputs(q, dt)
                status = native.run()
                if status == DONE:
                    return native.qd.copy()
            self._native_ready = self._fast_ready = False
            resume = int(native.report[3]) if status == RANK else 0  # the levels above stand
        else:
            q = self._write_inputs(q, dt)
        if not resume:  # (after a native step: the same inputs, what Python's step reads)
            problem = self.problem
            problem.trigger()
            if not math.isfinite(problem.input_sum.item()):
                self._name_non_finite_input(q)
        if native is not None:
            native.outcome[0] = 0.0  # (the last step was not native)
        qd = self._python_step(resume)
        if self._aims:  # re-aimed only where it can run (freeze and minimiser re-aim a level)
            assert native is not None
            self._native_ready = native.aim()
            self._fast_ready = self._native_ready and self._fast is not None
        return qd

    def _python_step(self, resume: int = 0) -> np.ndarray:
        """Solve the evaluated problem (softening or relaxing it when it is infeasible) and
        remember the command; from level ``resume`` when the native step solved the ones
        above (see :meth:`_solve_levels`)."""
        relaxed = self.problem.gap.item() > 0.0  # the bounds leave some joint no rate
        if relaxed:
            self._relax_bounds()
        try:
            qd = self._solve_levels(resume)
            if self._contacts and self._projection.rows_read_another_command():
                qd = self._settle_rows(qd)
            softened = False
        except InfeasibleError as infeasible:  # a backend's verdict, with the suspects named
            self._info.softened = False  # what `last` says if relaxing the rows fails too
            cut = self._soften()
            softened = cut is not None
            qd = cut if cut is not None else self._relax_rows(infeasible)
            relaxed |= not softened
        self.problem.qd_prev[...] = qd
        self._info.relaxed, self._info.softened = relaxed, softened
        return qd

    def _write_inputs(self, q: Any, dt: float) -> np.ndarray:
        """Write the step's inputs (``q``, ``dt``, the per-step state of tasks and
        constraints) and return ``q`` as an array (not yet checked to be finite); a task
        without a target is a named error."""
        problem = self.problem
        q = vector_fast(q, self._shape, "q")
        if dt != self._dt:
            problem.dt[0] = positive(dt, "dt")
            self._dt = dt
        if self._unready:
            self._unready = [t for t in self._unready if not t.ready]
            if self._unready:
                raise InvalidInputError(f"{self._unready[0]!r} has no target yet: set it before step()")
        hooks = self._hooks
        if hooks is not None:
            if hooks.updating:
                joint_vector(q, self.robot.n)  # numeric constraints get a checked q
            hooks.run(q, dt)
        problem.q[...] = q
        return q

    def _name_non_finite_input(self, q: np.ndarray) -> None:
        """Raise the named error for the NaN or inf that ``q`` or a parameter holds."""
        joint_vector(q, self.robot.n)
        self._name_non_finite_parameter()

    def _settle_rows(self, qd: np.ndarray) -> np.ndarray:
        """After a solve whose answer ``qd`` differs from the last command that rows with a
        pair in contact read to correct their linearisation at second order: solve again
        with those rows evaluated at the answer (:meth:`_solve_again`) while it still
        differs, at most ``_SECOND_ORDER_PASSES`` times. An infeasible pass puts the last
        command back before it raises."""
        problem = self.problem
        last_command = problem.qd_prev.copy()
        try:
            for _ in range(_SECOND_ORDER_PASSES):
                qd = self._solve_again(qd)
                if not self._projection.rows_read_another_command():
                    break
        except InfeasibleError:
            problem.qd_prev[...] = last_command
            raise
        return qd

    def _solve_levels(self, resume: int = 0) -> np.ndarray:
        """The top level's QP, then each lower one with the levels above frozen at their
        answer (module docstring), the figures of every solve summed into ``last``; from
        level ``resume`` on (> 0) when the native step solved the ones above it and stopped
        at a change of rank there (their answer and figures are its). With a compiler, a
        lower level whose minimiser under its frozen rows alone satisfies its bounds and
        rows takes it without an active-set solve (see :mod:`qpik.native_step`)."""
        levels, last, kernel = self._levels, self._info, self._native
        top = levels[0]
        last.levels = self._level_count
        if resume:
            assert kernel is not None
            self._overshoot(kernel.qd)  # the projection the contact test reads, as after a solve
            qd = self._inside.copy()
            last.status, last.iterations, last.solve_time = "optimal", int(kernel.report[0]), kernel.report[1]
        else:
            qd = self._solve_top(top)
            if last.levels == 1:  # `last` reads the backend's status
                return qd
            if self._top_solved:
                assert top.solver is not None
                last.status, last.iterations, last.solve_time = (
                    top.solver.status,
                    top.solver.iterations,
                    top.solver.solve_time,
                )
        for k in range(max(resume, 1), len(levels)):
            level = levels[k]
            if _freeze_levels_above(level, qd, kernel, k) == 0:
                last.status = f"{last.status}; level {k} has no freedom left"
                break
            inside = None if kernel is None else kernel.minimiser(k)
            if inside is not None:  # no active-set solve needed; projected (onto itself) as
                self._overshoot(inside)  # an answer is, for rows_read_another_command
                qd = self._inside.copy()
                continue
            try:
                # projected, so that the rows frozen for the next level hold exactly in the box
                qd = self._solve_level(level)
            except (InfeasibleError, SolverError) as exc:
                # q̇* satisfies this level's constraints, so a failure here is the backend
                # tripping on degeneracy: the higher levels' rates stand
                last.status = f"{exc}; level {k} kept the rates of level {k - 1}"
                break
            assert level.solver is not None
            last.status = level.solver.status
            last.iterations += level.solver.iterations
            last.solve_time += level.solver.solve_time
        return qd

    def _solve_top(self, top: Level) -> np.ndarray:
        """The top level's answer: with a compiler and DAQP, its unconstrained minimiser when
        that satisfies every bound and row (the native step's C, :meth:`NativeStep.minimiser`),
        else its backend's (``_top_solved`` says which, for ``last``)."""
        kernel = self._top_kernel
        inside = None if kernel is None else kernel.minimiser(0)
        self._top_solved = inside is None
        if inside is None:
            return self._solve_level(top)
        self._overshoot(inside)  # projected (onto itself) as an answer is
        last = self._info
        last.status, last.iterations, last.solve_time = "optimal", 0, 0.0
        return self._inside.copy()

    def _solve_level(self, level: Level) -> np.ndarray:
        """The level's QP solved, checked to be finite and at most a backend tolerance outside
        the bounds, and projected onto them (one compiled call reading the problem's bounds);
        a bad answer is a SolverError and resets the backend."""
        solver = level.solver
        assert solver is not None
        qd = solver.solve(level.qp)
        try:
            overshoot = self._overshoot(qd)
        except (TypeError, ValueError):
            solver.reset()
            raise SolverError(
                f"{solver.name} returned no solution of {self.robot.n} values: {qd!r}"
            ) from None
        if not overshoot <= BOUND_TOL2:  # also catches NaN
            solver.reset()
            if not np.all(np.isfinite(qd)):
                self._name_non_finite()
                raise SolverError(f"{solver.name} returned a non-finite q̇: {qd}")
            raise SolverError(f"{solver.name} returned q̇ outside its bounds by {np.sqrt(overshoot):.3g}")
        return self._inside.copy()

    def _name_non_finite_parameter(self) -> None:
        """Raise :class:`~qpik.InvalidInputError` naming the parameter that holds a NaN or an
        inf (written into a live view, which skips the checks of ``set_parameter``)."""
        for owner in self.problem.owners:
            for name, view in owner.parameters.items():
                if not np.all(np.isfinite(view)):
                    raise InvalidInputError(
                        f"{owner!r}: parameters[{name!r}] holds {view.tolist()}, not finite (a write "
                        "into its live view?); set it with set_parameter or the owner's setter"
                    )

    def _name_non_finite(self) -> None:
        """After a non-finite answer: raise :class:`~qpik.InvalidInputError` naming the task
        or constraint whose terms are NaN or inf at this q (a custom one's mistake, say),
        if any is; return when all are finite (then the backend is to blame)."""
        problem = self.problem
        q, dt, qd_prev = problem.q.copy(), float(problem.dt[0]), problem.qd_prev.copy()
        for task in self._tasks:
            terms = task.evaluate(self.robot, q, dt, qd_prev)
            for name in ("A", "b", "weight", "damping"):
                if not np.all(np.isfinite(getattr(terms, name))):
                    raise InvalidInputError(f"{task!r} gives a non-finite {name} at q = {q}")
        for column, owner in enumerate(problem.bound_owners):
            if np.any(np.isnan(problem.bounds_lb[:, column])) or np.any(
                np.isnan(problem.bounds_ub[:, column])
            ):
                raise InvalidInputError(f"{owner!r} gives NaN bounds at q = {q}")
        qp = problem.levels[0].qp
        bad = ~np.all(np.isfinite(qp.C), axis=1) | np.isnan(qp.l) | np.isnan(qp.u)
        if bad.any():
            rows = problem.qp_rows()
            label = problem.row_labels[rows[int(np.argmax(bad))]] if rows.size else "a row"
            raise InvalidInputError(f"{label} gives a NaN row at q = {q}")

    def _solve_again(self, qd: np.ndarray) -> np.ndarray:
        """Staged rows that correct their linearisation at second order read the last
        command; when this step's differs, evaluate them again with it and solve again
        (a fixed-point iteration on the command, at most ``_SECOND_ORDER_PASSES`` times,
        each bound the tightest seen so far, so that it settles; see
        :mod:`qpik.collision.screening`)."""
        problem = self.problem
        problem.qd_prev[...] = qd
        problem.restage()
        return self._solve_levels()

    def _soften(self) -> np.ndarray | None:
        r"""After an infeasible QP: where rows ask more than their hard floor (a collision
        pair's way back out, its second-order correction), cut each demand to the most the
        joint bounds admit, :math:`\max_{lb \le \dot q \le ub} c^T\dot q`, but not below
        its floor, and solve again; if that fails too, solve with the floors alone. None
        when no row has such a demand, or the floors alone conflict (then
        ``on_infeasible`` decides)."""
        problem = self.problem
        l = problem.levels[0].qp.l
        rows = problem.qp_rows()
        k = rows.size
        floor = problem.floor[rows]
        soft = ~np.isnan(floor) & (l[:k] > floor)
        if not soft.any():
            return None
        reach = self._reach(k)
        demand = l[:k].copy()
        for attempt in (np.maximum(floor, np.minimum(demand, reach)), floor):
            l[:k] = np.where(soft, attempt, demand)
            try:
                return self._solve_levels()
            except InfeasibleError:
                continue
        return None

    def _reach(self, k: int) -> np.ndarray:
        r""":math:`\max_{lb \le \dot q \le ub} c_i^T \dot q` for the QP's first ``k`` rows."""
        problem = self.problem
        return row_range(problem.levels[0].qp.C[:k], problem.lb, problem.ub)[1]

    def _relax_rows(self, exc: InfeasibleError) -> np.ndarray:
        r"""After an infeasible QP: widen the rows of relaxable constraints to admit the
        command that comes closest to meeting them within the bounds, nearest to standing
        still among those (:mod:`qpik.collision.shortfall`: a pair no command keeps from
        approaching brakes as hard as the joints allow; standing still where that fails),
        and solve again; raise :class:`~qpik.InfeasibleError` naming the rows that demand
        motion when no row is relaxable or it still fails."""
        problem = self.problem
        qp = problem.levels[0].qp
        l, u = qp.l, qp.u
        rows = problem.qp_rows()
        k = rows.size
        demanding = (l[:k] > 0.0) | (u[:k] < 0.0)
        names = [problem.row_labels[rows[i]] for i in np.flatnonzero(demanding)]
        widen = problem.relaxable[rows]
        if widen.any():
            relaxable = np.zeros(l.size, dtype=bool)
            relaxable[:k] = widen
            for point in (self._shortfall.closest, _standing_still):
                try:  # the closest command, else (the rows too degenerate for it) standing still
                    admitted = qp.C[:k] @ point(qp, relaxable, problem.lb, problem.ub)
                    np.minimum(l[:k], admitted, out=l[:k], where=widen)
                    np.maximum(u[:k], admitted, out=u[:k], where=widen)
                    return self._solve_levels()
                except InfeasibleError:
                    pass
        suspects = [*problem.row_owners, *problem.bound_owners]
        detail = f"; rows that demand motion: {', '.join(names)}" if names else ""
        raise InfeasibleError(
            f"{exc}; rows from {problem.row_owners}, bounds from {problem.bound_owners}{detail}",
            conflicts=names or map(repr, suspects),
        ) from None

    def _relax_bounds(self) -> None:
        """Apply ``on_infeasible`` to an empty box: raise, or relax ``problem.lb``/``ub`` in place."""
        problem = self.problem
        LB, UB = problem.bounds_lb, problem.bounds_ub
        names = self.robot.joint_names
        if self.on_infeasible == "raise":
            empty = np.flatnonzero(problem.lb > problem.ub)
            j = int(empty[0])
            lo, hi = int(np.argmax(LB[j])), int(np.argmin(UB[j]))
            a, b = problem.bound_owners[lo], problem.bound_owners[hi]
            raise InfeasibleError(
                f"no joint velocity satisfies the constraints: on {names[j]}, {a!r} needs "
                f"q̇ >= {LB[j, lo]:.4g} but {b!r} needs q̇ <= {UB[j, hi]:.4g}"
                + (f" (and {len(empty) - 1} more joints)" if len(empty) > 1 else ""),
                conflicts=(f"{a!r} lower bound on {names[j]}", f"{b!r} upper bound on {names[j]}"),
            )
        lb = np.full(self.robot.n, -np.inf)
        ub = np.full(self.robot.n, np.inf)
        hard_first = sorted(range(LB.shape[1]), key=lambda column: not problem.bound_owners[column].hard)
        for column in hard_first:  # the part of each bound in the interval, or its nearest rate
            low, high = np.clip(LB[:, column], lb, ub), np.clip(UB[:, column], lb, ub)
            # a constraint whose own bounds conflict (acceleration limits braking too late
            # for a position limit): the rate nearest to the last command
            torn, gentle = low > high, np.clip(problem.qd_prev, lb, ub)
            lb, ub = np.where(torn, gentle, low), np.where(torn, gentle, high)
        problem.lb[...], problem.ub[...] = lb, ub

    def __repr__(self) -> str:
        tasks = ", ".join(map(repr, self._tasks))
        constraints = ", ".join(map(repr, self._constraints))
        return (
            f"Controller({self.robot!r}, tasks=[{tasks}], constraints=[{constraints}], "
            f"solver={self._solver_name!r})"
        )

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled and copied as what it is made of (robot, tasks, constraints, backend and
        settings) and the last command: the copy builds its problem again (compiled code
        from the disk cache) and steps as this controller does, to the backend's tolerance
        (its workspace starts without a warm start)."""
        made_of = (
            self.robot,
            self._tasks,
            self._constraints,
            self._solver_name,
            self.on_infeasible,
            self.regularization,
        )
        return _restored, (made_of, self.problem.qd_prev.copy())


def _restored(made_of: tuple[Any, ...], qd_prev: np.ndarray) -> Controller:
    """A controller from what :meth:`Controller.__reduce__` kept."""
    controller = Controller(*made_of)
    controller.problem.qd_prev[...] = qd_prev
    return controller


def _standing_still(qp: Any, relaxable: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """The rate nearest 0 within ``lb ≤ q̇ ≤ ub`` (``qp`` and ``relaxable`` unread)."""
    return np.minimum(np.maximum(0.0, lb), ub)


def _without(items: list[Any], item: object) -> list[Any]:
    if not any(x is item for x in items):
        raise InvalidInputError(f"{item!r} is not part of this controller")
    return [x for x in items if x is not item]


class _BoundsProjection:
    """A level's answer projected onto the bounds by the compiled :func:`_projector`:
    :meth:`overshoot` projects it, :attr:`inside` then holds the projection, and
    :meth:`rows_read_another_command` says whether the step's rows are to be evaluated
    again at it."""

    __slots__ = ("_answer", "_compiled", "_overshoot", "_project", "_restage", "inside")

    def __init__(self, problem: Problem) -> None:
        compiled = self._compiled = _projector(problem)  # holds the buffers its trigger runs on
        self._project = compiled.trigger
        self._answer = compiled.inputs[0]
        self.inside = compiled.outputs["inside"][:, 0]
        self._overshoot = compiled.outputs["overshoot"]
        self._restage = compiled.outputs["restage"][:, 0]

    def overshoot(self, qd: np.ndarray) -> float:
        """Project ``qd`` (TypeError or ValueError when it is not n numbers) and return its
        squared distance from the bounds (NaN when it is not finite)."""
        self._answer[...] = qd
        self._project()
        return self._overshoot.item()  # type: ignore[no-any-return]

    def rows_read_another_command(self) -> bool:
        """Whether, for the answer last projected, staged or numeric rows with a pair in
        contact read a last command that differs from it by more than ``SAME_COMMAND``
        per step: their second-order correction then extrapolated the wrong motion."""
        return self._restage[0] > 0.0  # type: ignore[no-any-return]


def _projector(problem: Problem) -> CompiledFunction:
    r"""Compiled :math:`\dot q \mapsto` (``inside`` :math:`= \min(\max(\dot q, lb), ub)`,
    ``overshoot`` :math:`= \|\dot q - \text{inside}\|^2`, ``restage``: 1 where the command
    moved from the last one, :math:`\Delta t \max_j |\text{inside}_j - \dot q_{prev,j}|`,
    by more than ``SAME_COMMAND`` while a staged or numeric constraint reports a pair in
    contact, whose rows then read the new command, else 0), reading lb, ub, the last
    command, Δt and the contact counts straight from the problem's buffers."""
    n, count = problem.robot.n, len(problem.contacts)
    qd, lb, ub, last = (ca.SX.sym(name, n) for name in ("qd", "lb", "ub", "last"))
    dt, contacts = ca.SX.sym("dt"), [ca.SX.sym(f"contact{k}") for k in range(count)]
    inside = ca.fmin(ca.fmax(qd, lb), ub)
    change = ca.mmax(ca.fabs(inside - last))
    touching = ca.sum1(ca.vertcat(*contacts)) > 0 if count else ca.SX(0)
    outputs = {
        "inside": inside,
        "overshoot": ca.sumsqr(qd - inside),
        "restage": ca.logic_and(change * dt > SAME_COMMAND, touching),
    }
    function = dense_function(f"qpik_project_{n}_{count}", [qd, lb, ub, last, dt, *contacts], outputs)
    inputs = [None, problem.lb, problem.ub, problem.qd_prev, problem.dt]
    inputs += [contact.reshape(-1) for contact in problem.contacts]
    return CompiledFunction(function, jit=problem.robot.jit, inputs=inputs)


def _freeze_levels_above(level: Level, qd: np.ndarray, kernel: NativeStep | None, k: int) -> int:
    r"""Write the rows :math:`Z_k \dot q = Z_k \dot q^*` that hold the levels above
    ``level`` (level ``k``) at their answer :math:`\dot q^*` into its QP, and, while a row
    is dropped, the penalty's :math:`g_k - P_k \dot q^*` (see :mod:`qpik.problem`), with
    the native step's C (``kernel``) when there is one, so that both steps compute them
    alike; the number of directions the rows leave free (0: they pin every joint, and
    nothing is left for the level to do)."""
    frozen, independent, mask = level.frozen, level.independent, level.independent_mask
    assert frozen is not None and independent is not None and mask is not None
    assert level.held is not None and level.compiled_g is not None and level.held_g is not None
    # the mask is an exact integer up to 52 rows; beyond, the rows themselves are compared
    changed = mask.item() != level.held_mask
    if changed or (
        independent.size > 52 and not np.array_equal(level.held_rows, np.flatnonzero(independent))
    ):
        level.held_mask = int(mask.item())  # rank changed: new rows, new workspace size
        level.held_rows = np.flatnonzero(independent)
        rows = level.held_rows.size
        every = rows == independent.size
        # all rows held: the QP reads the compiled outputs themselves; otherwise its own copies
        A = frozen if every else np.empty((rows, frozen.shape[1]))
        g = level.compiled_g if every else level.held_g
        level.qp = replace(level.qp, A=A, b=np.empty(rows), g=g)
    A = level.qp.A
    free = frozen.shape[1] - A.shape[0]
    if free == 0:
        return 0
    if kernel is not None:
        return kernel.freeze(k, qd)
    if A is not frozen:
        np.take(frozen, level.held_rows, axis=0, out=A)
        np.matmul(level.held, qd, out=level.held_g)
        np.subtract(level.compiled_g, level.held_g, out=level.held_g)
    np.matmul(A, qd, out=level.qp.b)
    return free
