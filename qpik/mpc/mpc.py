r"""``qpik.MPC``: the same tasks and constraints over a receding horizon.

A kinematic model predictive controller: states :math:`q_0..q_N`, inputs (joint rates)
:math:`\dot q_0..\dot q_{N-1}`, :math:`q_{k+1} = q_k + \Delta t\,\dot q_k`. Every task
with an error contributes :math:`\tfrac12 w\|e(q_k)\|^2` at stages 1..N (the terminal
stage times ``terminal_weight``), rate tasks (:class:`~qpik.tasks.DampingTask`, …)
their per-step terms on every input. Priorities become weight ratios
(:data:`~qpik.mpc.stage.PRIORITY_RATIO` per level). A task's ``gain``, ``lm_damping``
and feed-forward twist belong to the per-step controller: the horizon itself decides how
fast an error closes, and :meth:`MPC.set_reference` tells it where targets go.

Constraints, any that a :class:`~qpik.Controller` takes, act through their own build on
every stage (:mod:`qpik.mpc.terms`): stage k's input obeys the constraint's bounds and
rows at stage k's state after the input before it. The first stage's are exact (the
per-step controller's box and rows at the current state); the later stages' are read
along the plan, joint position, rate and rate-change limits exactly, the rest
linearised. After every solve the plan is *repaired*: run forward from the current
state, each input clipped into its stage's exact bounds at the state reached
(:meth:`~qpik.mpc.terms.StageTerms.repair`). So every plan keeps every bound on every
stage exactly, and the next step's QP, linearised along this plan shifted by one stage
(its last input braked), has the shifted plan among its solutions' candidates: a plan at
a solver's tolerance never leaves the next QP without a feasible point.

Methods:

- ``"rti"`` (default): the real-time iteration (Diehl et al.). One Gauss–Newton QP per
  step, linearised along the last plan shifted by one stage. When every row besides the
  joint structure is implied by the input bounds and the structure itself is (far from
  the position limits, rates that cannot reach their limits within the horizon), the QP
  is a box-bounded LQ problem, solved in O(N) by projected Newton with a Riccati
  recursion (:mod:`qpik.mpc.lq`, :mod:`qpik.mpc.riccati`; ``structured=False`` turns
  this off). Otherwise it is condensed onto the inputs and solved by a qpik backend
  (default DAQP, warm-started: of DAQP, qpOASES and ProxQP it has the shortest steps
  under hostile targets, ``benchmarks/mpc.py --hostile-solvers``). ``last.structured``
  says which ran.
- ``"sqp"``: the same QPs iterated from the shifted plan until the inputs change by
  less than ``tolerance`` (Gauss–Newton SQP).
- ``"nlp"``: the full nonlinear program with ipopt (:mod:`qpik.mpc.nlp`), the reference;
  for constraints whose terms are joint limits alone.

With a horizon of one stage, ``"rti"`` is the per-step :class:`~qpik.Controller`
(same tasks, weights and constraints, gain ``None``): its cost is the per-step QP's
times :math:`\Delta t^2`.

Infeasibility, in this order, each saying so in ``last.status``: rows whose demand
exceeds their hard floor (a collision pair's way back out) are cut to the most the
inputs admit (the first input's box, widened by the rate-change limits stage by stage),
not below the floor, then to the floor (``last.softened``; as the per-step controller
softens, :mod:`qpik.mpc.horizon_rows`); then the predictions are dropped for that step
(the rate-change, stopping and other rows past the first stage; ``last.relaxed``), which
leaves the first stage's box and rows, positions and rates: any first input in its
box, then rest, satisfies them; then the first stage's rows of a constraint that may be
relaxed (``on_infeasible="relax"``) admit the most the box allows; else
:class:`~qpik.InfeasibleError`. The first input always keeps its box: positions, rates,
accelerations against the last command and braking room (it brakes as hard as the box
allows, no harder).

Time: ``time_budget`` (s, default Δt/2) bounds a step (:mod:`qpik.mpc.budget`). A dense
QP gets the iterations and the seconds left (DAQP stops there and keeps its working set
for the next step; a backend that cannot be stopped runs to its end); sqp starts no QP
past the budget. A QP stopped early has no solution: the step executes the last sqp
iterate or the per-step controller's command (:mod:`qpik.mpc.fallback`), which keeps
every limit, and ``last.fallback`` and ``last.status`` say so. What cannot be interrupted
(a QP's setup) may overrun the budget, by :data:`~qpik.mpc.budget.TIME_MARGIN` at most
when the estimates hold; ``benchmarks/mpc.py`` measures the step times. For DAQP the dense
QP is handed over as a least-distance problem (:mod:`qpik.mpc.least_distance`), which
cuts the setup. With ``qp_form="stage"`` the constrained QP is the sparse stage form
solved by PIQP's interior point method (:mod:`qpik.mpc.stage_form`), which the budget
stops by its iterations alone.
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from qpik._checks import integer, joint_vector, positive, take_turn, vector_fast
from qpik.constraints.base import Constraint
from qpik.exceptions import InfeasibleError, InvalidInputError, SolverError
from qpik.mpc.budget import TimeBudget
from qpik.mpc.condensed import CondensedQP
from qpik.mpc.fallback import FALLBACKS, PerStepQP
from qpik.mpc.horizon_rows import HorizonRows
from qpik.mpc.least_distance import LeastDistanceQP
from qpik.mpc.lq import HorizonLQ
from qpik.mpc.nlp import HorizonNLP
from qpik.mpc.stage import StageModel
from qpik.mpc.stage_form import StageFormQP
from qpik.mpc.terms import StageTerms
from qpik.problem import check_items
from qpik.robot import Robot
from qpik.solvers import make_solver
from qpik.solvers.base import LimitReachedError, QPSolver
from qpik.tasks.base import Task

Method = Literal["rti", "sqp", "nlp"]
METHODS = ("rti", "sqp", "nlp")
# backends handed the dense QP as a least-distance problem (qpik.mpc.least_distance)
_LEAST_DISTANCE = ("daqp",)
_BOUND_TOL = 1e-6  # rad/s: largest backend overshoot of the first input's box that is projected back


@dataclass(frozen=True)
class Plan:
    """A predicted motion over N stages.

    Attributes:
        q (numpy.ndarray): the states, shape ``(N+1, n)``, rad or m, from the current one.
        qd (numpy.ndarray): the inputs, shape ``(N, n)``, rad/s or m/s.
        t (numpy.ndarray): the times of the states, shape ``(N+1,)``, s, on the MPC's clock.
    """

    q: np.ndarray
    qd: np.ndarray
    t: np.ndarray


@dataclass
class MPCInfo:
    """What the last step did: ``status`` (the backend's, and what the step had to give up),
    QP ``iterations`` summed over the step's QPs (or ipopt's), the ``qps`` solved and how
    many of them by the structure-exploiting path (``structured``, :mod:`qpik.mpc.lq`),
    the step's wall ``solve_time`` (s), the plan's ``cost`` (the horizon's objective, the
    Gauss–Newton model's for rti/sqp), whether demands were cut towards their floors
    (``softened``), predictions or rows ``relaxed``, what the step executed when a QP did
    not finish within its time budget (``fallback``), and the norm of each error task's
    error at the current state (``errors``, a copy).

    Attributes:
        status (str): the backend's status, and what the step had to give up.
        iterations (int): QP iterations summed over the step's QPs (or ipopt's).
        qps (int): the QPs solved.
        structured (int): how many of them by the structure-exploiting path.
        solve_time (float): the step's wall time, s.
        cost (float): the plan's cost.
        relaxed (bool): predictions or rows were relaxed.
        softened (bool): demands were cut to what the joints admit or to their floors.
        fallback (str): "" when the step's QPs finished; else what it executed
            (one of :data:`~qpik.mpc.FALLBACKS`: the last sqp iterate, the per-step command).
        iteration_limit (int): the last dense QP's iteration limit from the time budget
            (0: none).
        errors (numpy.ndarray | None): one norm per error task (m or rad, as its rows).
    """

    status: str = "not run"
    iterations: int = 0
    qps: int = 0
    structured: int = 0
    solve_time: float = 0.0
    cost: float = math.nan
    relaxed: bool = False
    softened: bool = False
    fallback: str = ""
    iteration_limit: int = 0
    errors: np.ndarray | None = None


Reference = Callable[[float], Any] | np.ndarray


Box = tuple[np.ndarray, np.ndarray]  # lower and upper bounds


class MPC:
    """Receding-horizon controller over ``horizon`` stages of ``dt`` seconds (see the
    module docstring). ``mpc.step(q)`` returns the first input :math:`\\dot q_0`;
    ``mpc.plan`` is the whole predicted motion; ``mpc.last`` what the step did.

    Args:
        robot: the arm.
        tasks: its tasks (at least one).
        constraints: any qpik constraints (their builds act on every stage).
        horizon: N, the number of stages (≥ 1).
        dt: the stage length (s).
        method: ``"rti"``, ``"sqp"`` or ``"nlp"``.
        solver: the backend of the constrained QPs (any qpik backend name).
        terminal_weight: the last stage's weight on the state terms.
        regularization: ε, on every input.
        max_iterations: sqp's QPs per step at most.
        tolerance: sqp's stopping change of the inputs (rad/s).
        rows_per_stage: the most binding rows (beyond the joint structure) kept per
            predicted stage; the first stage keeps all of its own.
        structured: allow the O(N) box-LQ path.
        time_budget: s per step, default dt/2; None for no limit. A dense QP that would
            not finish within it is stopped, and the step falls back (module docstring).
            A budget in wall time makes the answer depend on how fast the machine runs
            that step: pass None where runs must repeat exactly (tests, replays).
        qp_iteration_limit: the most iterations of one dense QP, whatever the time
            (None: what the time budget allows).
        warm_start: each dense QP starts from the last one's working set; False starts
            every one from an empty set (to measure what the warm start saves).
        qp_form: the constrained QP's form: ``"condensed"`` onto the inputs, solved by
            ``solver``, or ``"stage"``, the sparse stage form solved by PIQP, an interior
            point method (:mod:`qpik.mpc.stage_form`; needs the piqp package), whose step
            times vary less under hostile targets; ``solver`` then solves the per-step
            fallback alone.
    """

    def __init__(
        self,
        robot: Robot,
        tasks: Iterable[Task],
        constraints: Iterable[Constraint] = (),
        horizon: int = 20,
        dt: float = 0.01,
        method: Method = "rti",
        solver: str = "daqp",
        terminal_weight: float = 1.0,
        regularization: float = 1e-9,
        max_iterations: int = 30,
        tolerance: float = 1e-9,
        rows_per_stage: int = 6,
        structured: bool = True,
        time_budget: float | Literal["default"] | None = "default",
        qp_iteration_limit: int | None = None,
        warm_start: bool = True,
        qp_form: str = "condensed",
    ) -> None:
        self._check(robot, horizon, method, rows_per_stage)
        self.tasks, self.constraints = list(tasks), list(constraints)
        check_items(self.tasks, self.constraints, "an MPC")
        self._unready = list(self.tasks)  # tasks not yet seen ready (a target, once set, stays)
        self._shape = (robot.n,)
        self._idle = [True]  # the step's token (see step)
        self.robot, self.horizon, self.method = robot, horizon, method
        self.dt = positive(dt, "dt")
        self._settings(max_iterations, tolerance, time_budget, qp_iteration_limit, warm_start)
        self._build(solver, terminal_weight, regularization, rows_per_stage, structured, qp_form)
        self._references: dict[int, tuple[Task, int, slice, Reference]] = {}
        self.last = MPCInfo()
        self.reset()

    def _settings(
        self,
        max_iterations: int,
        tolerance: float,
        time_budget: float | Literal["default"] | None,
        qp_iteration_limit: int | None,
        warm_start: bool,
    ) -> None:
        """The solve's settings, checked (the class docstring says what each means)."""
        self.max_iterations = int(positive(max_iterations, "max_iterations"))
        self.tolerance = positive(tolerance, "tolerance")
        self.time_budget = (
            self.dt / 2
            if time_budget == "default"
            else (None if time_budget is None else positive(time_budget, "time_budget"))
        )
        self.qp_iteration_limit = (
            None if qp_iteration_limit is None else integer(qp_iteration_limit, "qp_iteration_limit", 1)
        )
        self.warm_start = bool(warm_start)
        self._budget = TimeBudget()

    def _build(
        self,
        solver: str,
        terminal_weight: float,
        regularization: float,
        rows_per_stage: int,
        structured: bool,
        qp_form: str = "condensed",
    ) -> None:
        """The horizon's pieces: the stage terms of the constraints and the stage model of
        the tasks (both from :mod:`qpik.assembly`), the horizon's extra rows, the condensed
        QP and its backend (or the stage form), the per-step fallback, the unconstrained LQ
        and the NLP."""
        robot, horizon = self.robot, self.horizon
        self.terms = StageTerms(robot, self.constraints, self.dt, horizon)
        structure = self.terms.structure
        self.stage = StageModel(
            robot, self.tasks, self.dt, horizon + 1, positive(regularization, "regularization")
        )
        self.rows = HorizonRows(self.terms, horizon, rows_per_stage)
        if self.method == "nlp" and (self.terms.row_count or self.terms.numeric):
            raise InvalidInputError(
                "method='nlp' takes constraints of joint limits alone (rows such as CollisionAvoidance's "
                "need 'rti' or 'sqp')"
            )
        self.condensed = CondensedQP(
            robot.n,
            horizon,
            self.dt,
            structure,
            positive(terminal_weight, "terminal_weight"),
            self.rows.capacity,
        )
        self.solver: QPSolver = make_solver(solver)
        self._least_distance = (
            LeastDistanceQP.of(self.condensed, self.rows.first)
            if self.solver.name in _LEAST_DISTANCE and qp_form == "condensed"
            else None
        )
        self._per_step = PerStepQP(robot.n, self.rows.first, make_solver(solver))
        self.lq = HorizonLQ(robot.n, horizon, self.dt, structure) if structured else None
        self.stage.scale[1:, 0] = self.condensed.beta / self.dt**2
        self._nlp = HorizonNLP(self.stage, self.condensed) if self.method == "nlp" else None
        self._stage_form = StageFormQP.of(qp_form, self.condensed, self.rows, self.stage)

    @staticmethod
    def _check(robot: Robot, horizon: int, method: str, rows_per_stage: int) -> None:
        if not isinstance(robot, Robot):
            raise InvalidInputError(f"robot must be a qpik Robot, got {robot!r}")
        integer(horizon, "horizon", 1)
        if method not in METHODS:
            raise InvalidInputError(f"method must be one of {METHODS}, got {method!r}")
        integer(rows_per_stage, "rows_per_stage", 1)

    # -- state -------------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the plan, the previous command (zero) and the clock (t = 0)."""
        n, N = self.robot.n, self.horizon
        self._inputs = np.zeros((N, n))
        self._states = np.zeros((N + 1, n))
        self._previous = np.zeros(n)
        self.time = 0.0
        self.solver.reset()
        if self._least_distance is not None:  # the backend's workspace now, not in the first step
            self._least_distance.set_up(self.solver)

    @property
    def plan(self) -> Plan:
        """The last step's predicted motion (copies)."""
        t = self.time - self.dt + self.dt * np.arange(self.horizon + 1)
        return Plan(self._states.copy(), self._inputs.copy(), t)

    # -- preview -----------------------------------------------------------------------------

    def set_reference(self, task: Task, targets: Sequence[Any] | Callable[[float], Any]) -> None:
        """Per-stage targets for ``task`` (one of this MPC's): a sequence of N targets for
        stages 1..N of the coming step (poses for a pose task, joint vectors for a
        posture task), or a callable of time, asked at every step for the times of
        stages 1..N. It stays in force until replaced or :meth:`clear_reference`; without
        one, the task's own target holds over the whole horizon.

        Args:
            task: one of this MPC's tasks, with a target.
            targets: N targets (4×4 poses in m for a pose task, shape ``(N, 4, 4)``; joint
                vectors of shape ``(N, n)`` for a posture task), or a function of the time
                (s) that gives one target.

        Raises:
            InvalidInputError: not one of this MPC's tasks, a task without a target, or not N
                valid targets.
        """
        index = next((i for i, o in enumerate(self.stage.owners) if o is task), None)
        if index is None or not any(t is task for t in self.tasks):
            raise InvalidInputError(f"{task!r} is not one of this MPC's tasks")
        if callable(targets):
            name, _ = task.stage_target(targets(self.time + self.dt))
            values: Reference = targets
        else:
            name, values = task.stage_targets(targets, self.horizon)
        self._references[id(task)] = (task, index, _slice_of(task, name), values)

    def clear_reference(self, task: Task) -> None:
        """Back to the task's own target over the whole horizon.

        Args:
            task: one of this MPC's tasks.
        """
        self._references.pop(id(task), None)

    def _fill_parameters(self) -> None:
        stage = self.stage
        stage.fill_parameters()
        times = self.time + self.dt * np.arange(1, self.horizon + 1)
        for task, index, where, values in self._references.values():
            if callable(values):
                values = task.stage_targets([values(float(t)) for t in times], self.horizon)[1]
            stage.params[index][1:, where] = values

    # -- the step ----------------------------------------------------------------------------

    def step(self, q: Any) -> np.ndarray:
        """The first input :math:`\\dot q_0` (rad/s or m/s) for the state ``q``.

        One step at a time: a call from another thread while a step runs raises
        :class:`~qpik.ConcurrentUseError` at once and changes nothing.

        Args:
            q: the current joint positions, shape ``(n,)`` (rad or m).

        Returns:
            numpy.ndarray: :math:`\\dot q_0`, shape ``(n,)``.

        Raises:
            InvalidInputError: ``q`` has the wrong shape or is not finite.
            InfeasibleError: the constraints admit no input.
            SolverError: the backend failed.
            ConcurrentUseError: another thread's step on this MPC is running.
        """
        take_turn(self._idle, "an MPC")
        try:
            return self._step(q)
        finally:
            self._idle.append(True)

    def _step(self, q: Any) -> np.ndarray:
        q = vector_fast(q, self._shape, "q")
        if not math.isfinite(float(q @ q)):  # NaN or inf somewhere: say where
            joint_vector(q, self.robot.n)
        if self._unready:
            self._unready = [t for t in self._unready if not t.ready]
            if self._unready:
                raise InvalidInputError(f"{self._unready[0]!r} has no target yet: set it before step()")
        start = time.perf_counter()
        self._budget.start(self.time_budget, self.qp_iteration_limit)
        last = self.last
        last.status, last.iterations, last.qps, last.structured = "not run", 0, 0, 0
        last.relaxed = last.softened = False
        last.fallback, last.iteration_limit = "", 0
        self.terms.prepare(q)
        self._fill_parameters()
        first = self._first_box(q)
        guess = self._shifted(q)
        if self._nlp is not None:
            inputs = self._solve_nlp(q, first, guess)
        else:
            inputs = self._solve_qps(q, first, guess)
        self._inputs, self._states = inputs, self.terms.repair(q, self._previous, inputs)[1]
        qd = inputs[0].copy()
        self._previous = qd.copy()
        self.time += self.dt
        last.solve_time = time.perf_counter() - start
        return qd

    def _first_box(self, q: np.ndarray) -> Box:
        """The first input's exact box; where it is empty, the hard constraints' bounds
        first, then the others in order, each skipped on a joint it would empty (as the
        per-step controller relaxes), and the step says so."""
        lb, ub, each_lb, each_ub = self.terms.box(q, self._previous)
        if np.all(lb <= ub):
            return lb.copy(), ub.copy()
        low, high = np.full(lb.size, -np.inf), np.full(lb.size, np.inf)
        order = sorted(range(each_lb.shape[1]), key=lambda c: not self.terms.hard[c])
        for c in order:
            keep = np.maximum(low, each_lb[:, c]) <= np.minimum(high, each_ub[:, c])
            low = np.where(keep, np.maximum(low, each_lb[:, c]), low)
            high = np.where(keep, np.minimum(high, each_ub[:, c]), high)
        self.last.relaxed = True
        return low, high

    def _shifted(self, q: np.ndarray) -> np.ndarray:
        """The last plan shifted by one stage, its new last input braked (rest, clipped
        into its box), repaired into every stage's bounds from the current state."""
        shifted = np.empty_like(self._inputs)
        shifted[:-1], shifted[-1] = self._inputs[1:], 0.0
        return self.terms.repair(q, self._previous, shifted)[0]

    def _rollout(self, q: np.ndarray, inputs: np.ndarray, states: np.ndarray) -> np.ndarray:
        """The states (N+1, n) the inputs (N, n) lead to from q, written into ``states``."""
        states[0] = q
        np.cumsum(inputs, axis=0, out=states[1:])
        states[1:] *= self.dt
        states[1:] += q
        return states

    def _linearise(self, q: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Evaluate the stages (costs and constraint terms) along the plan of ``inputs``
        from ``q``; its states."""
        stage = self.stage
        states = self._rollout(q, inputs, stage.q)
        stage.qd_prev[0] = self._previous
        stage.qd_prev[1:] = inputs
        stage.trigger()
        self.terms.evaluate(states, inputs, self._previous)
        self.last.errors = stage.errors[0].copy()  # stage 0 is the current state
        return states

    def _solve_qps(self, q: np.ndarray, first: Box, guess: np.ndarray) -> np.ndarray:
        inputs, last = guess, self.last
        rounds = 1 if self.method == "rti" else self.max_iterations
        for done in range(rounds):
            if done and self._budget.spent:  # sqp: the iterate so far
                last.fallback = FALLBACKS[0]
                last.status = f"{last.status}; stopped at the time budget after {done} QPs"
                break
            states = self._linearise(q, inputs)
            try:
                new = self._solve_once(q, first, states, inputs)
            except _OutOfTimeError as stopped:
                if done:
                    last.fallback = FALLBACKS[0]
                    last.status = f"{stopped}; {FALLBACKS[0]} executed at the time budget"
                    return inputs
                return self._fall_back(q, first, states, guess, str(stopped))
            change = float(np.max(np.abs(new - inputs)))
            inputs = new
            if change < self.tolerance:
                break
        return inputs

    def _solve_once(self, q: np.ndarray, first: Box, states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """One QP along the plan (states, inputs): structured when it may be, else dense and
        repaired."""
        qp = self.condensed.qp
        lb, ub = qp.lb.copy(), qp.ub.copy()
        lb[: q.size], ub[: q.size] = first
        written = self.rows.write(
            q, self._previous, states, inputs, lb, ub, qp.C, qp.l, qp.u, self.condensed.extra.start
        )
        if not written:
            new = self._solve_box(q, first, inputs)
            if new is not None:
                return new
        self.condensed.update(q, first, states, self.stage)
        new = self._solve_dense(q).reshape(inputs.shape)
        self.last.cost = self.condensed.model_cost(q, states, new, self.stage)
        repaired = self.terms.repair(q, self._previous, new)[0]
        if not float(np.max(np.abs(repaired[0] - new[0]))) <= _BOUND_TOL:
            self.solver.reset()
            raise SolverError(f"{self.solver.name} returned a first input outside its box")
        return repaired

    def _solve_box(self, q: np.ndarray, first: Box, inputs: np.ndarray) -> np.ndarray | None:
        """The structure-exploiting path (:mod:`qpik.mpc.lq`): when the input bounds imply
        the joint structure; None otherwise, or when it does not converge."""
        lq, last = self.lq, self.last
        if lq is None or not lq.usable or not lq.implied(q, self._previous):
            return None
        solution = lq.solve(q, self._previous, first, inputs, self.stage)
        if solution is None:
            return None
        last.status, last.qps, last.structured = "optimal", last.qps + 1, last.structured + 1
        last.iterations += lq.box.iterations
        last.cost = solution[1]
        return solution[0]

    def _solve_dense(self, q: np.ndarray) -> np.ndarray:
        """The condensed QP, softened and relaxed in turn while infeasible (module
        docstring)."""
        qp, rows = self.condensed.qp, self.rows
        steps: list[tuple[str, Callable[[], bool]]] = [
            ("", lambda: True),
            ("demands cut to what the joints admit", lambda: rows.soften_to_reach(qp.l)),
            ("demands cut to their floors", lambda: rows.soften(qp.l)),
            ("predictions dropped", self._drop_predictions),
            ("first-stage rows relaxed", lambda: rows.relax_first(qp.C, qp.l, qp.u, qp.lb, qp.ub)),
        ]
        return self._relaxing(self._solve_qp, steps)

    def _relaxing(
        self, solve: Callable[[], np.ndarray], steps: list[tuple[str, Callable[[], bool]]]
    ) -> np.ndarray:
        """``solve()`` after each of ``steps`` (name, apply: whether it changed anything)
        in turn while infeasible, saying which it took."""
        qp, last, rows = self.condensed.qp, self.last, self.rows
        failure: InfeasibleError | None = None
        for name, apply in steps:
            if not apply():
                continue
            try:
                U = solve()
            except InfeasibleError as exc:
                failure = exc
                continue
            if name:
                last.status = f"{last.status}; {name}"
                last.softened |= name.startswith("demands")
                last.relaxed |= not name.startswith("demands")
            return U
        assert failure is not None
        suspects = rows.demanding(qp.l, qp.u)
        raise InfeasibleError(
            f"{failure}; the first stage's rows conflict with its box: {', '.join(suspects)}",
            conflicts=suspects,
        ) from None

    def _drop_predictions(self) -> bool:
        self.condensed.relax()
        self.rows.drop_predictions(self.condensed.qp.l, self.condensed.qp.u)
        return True

    def _solve_qp(self) -> np.ndarray:
        """The dense QP within what is left of the time budget (:mod:`qpik.mpc.budget`);
        raises :class:`_OutOfTimeError` when it does not finish there."""
        last, qp, budget = self.last, self.condensed.qp, self._budget
        solver: QPSolver | StageFormQP = self.solver if self._stage_form is None else self._stage_form
        limits = budget.limits()
        if limits is None:
            raise _OutOfTimeError("no time left in the budget for the dense QP")
        last.iteration_limit = limits[0] or 0
        solver.limit(*limits)
        if not self.warm_start:
            solver.reset()
        begin = time.perf_counter()
        form = self._least_distance
        try:
            if self._stage_form is not None:
                U = self._stage_form.solve()
            elif form is None:
                U = self.solver.solve(qp)
            else:
                self.solver.use_rows(form.write())
                U = form.inputs(self.solver.solve(form.qp))
        except LimitReachedError as stopped:
            last.iterations += solver.iterations
            budget.record(time.perf_counter() - begin, solver.solve_time, solver.iterations)
            raise _OutOfTimeError(f"{stopped.status} after {solver.iterations} iterations") from None
        budget.record(time.perf_counter() - begin, solver.solve_time, solver.iterations)
        last.status = solver.status
        last.iterations += solver.iterations
        last.qps += 1
        if not np.all(np.isfinite(U)) or U.shape != qp.g.shape:
            solver.reset()
            raise SolverError(f"{solver.name} returned no finite plan")
        return U

    def _fall_back(
        self, q: np.ndarray, first: Box, states: np.ndarray, guess: np.ndarray, why: str
    ) -> np.ndarray:
        """The plan of :mod:`qpik.mpc.fallback` when the QP did not finish in time: the
        per-step command ahead of the shifted plan ``guess``, repaired."""
        qp, rows, last, n = self.condensed.qp, self.rows, self.last, q.size
        block = slice(self.condensed.extra.start, self.condensed.extra.start + rows.first)
        per_step = self._per_step
        per_step.write(q, first, states, self.stage, float(self.condensed.beta[0]), self.dt)
        steps: list[tuple[str, Callable[[], bool]]] = [
            ("", lambda: True),
            ("demands cut to what the joints admit", lambda: rows.soften_to_reach(qp.l)),
            ("demands cut to their floors", lambda: rows.soften(qp.l)),
            ("first-stage rows relaxed", lambda: rows.relax_first(qp.C, qp.l, qp.u, qp.lb, qp.ub)),
        ]
        last.status = f"{why}; {FALLBACKS[1]} executed at the time budget"
        command = self._relaxing(lambda: per_step.solve(qp.C[block, :n], qp.l[block], qp.u[block]), steps)
        inputs = guess.copy()
        inputs[0] = command
        last.fallback = FALLBACKS[1]
        last.cost = self.condensed.model_cost(q, states, inputs, self.stage)
        return self.terms.repair(q, self._previous, inputs)[0]

    def _solve_nlp(self, q: np.ndarray, first: Box, guess: np.ndarray) -> np.ndarray:
        assert self._nlp is not None
        condensed, last = self.condensed, self.last
        self._linearise(q, guess)  # the bounds and the current errors
        condensed.update(q, first, self.stage.q, self.stage)
        try:
            inputs = self._nlp.solve(q, self._previous, guess)
        except InfeasibleError:
            condensed.relax()
            last.relaxed = True
            inputs = self._nlp.solve(q, self._previous, guess)
        last.status, last.iterations, last.qps = self._nlp.status, self._nlp.iterations, 0
        last.cost = self._nlp.cost
        return self.terms.repair(q, self._previous, inputs)[0]

    def __repr__(self) -> str:
        tasks = ", ".join(map(repr, self.tasks))
        constraints = ", ".join(map(repr, self.constraints))
        return (
            f"MPC({self.robot!r}, tasks=[{tasks}], constraints=[{constraints}], horizon={self.horizon}, "
            f"dt={self.dt:g}, method={self.method!r}, solver={self.solver.name!r})"
        )

    _made_with: tuple[tuple[Any, ...], dict[str, Any]]  # the arguments of the call that made it

    def __new__(cls, *args: Any, **kwargs: Any) -> MPC:
        """An MPC that keeps the arguments it was made with, for :meth:`__reduce__`."""
        mpc = super().__new__(cls)
        mpc._made_with = (args, kwargs)
        return mpc

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled and copied as the arguments it was made with (its own tasks and
        constraints) and its state (plan, last command, clock, previews): the copy builds
        its model again (compiled code from the disk cache) and steps as this MPC does, to
        the backend's tolerance (its workspace starts without a warm start)."""
        args, kwargs = self._made_with
        arguments = inspect.signature(type(self).__init__).bind(self, *args, **kwargs).arguments
        del arguments["self"]
        arguments |= {"tasks": self.tasks, "constraints": self.constraints}
        state = {
            "_inputs": self._inputs,
            "_states": self._states,
            "_previous": self._previous,
            "time": self.time,
            "_unready": self._unready,
            "references": list(self._references.values()),
        }
        return _restored, (type(self), arguments, state)


class _OutOfTimeError(Exception):
    """A dense QP that did not finish within the step's time budget (its words)."""


def _restored(kind: type[MPC], arguments: dict[str, Any], state: dict[str, Any]) -> MPC:
    """An MPC from what :meth:`MPC.__reduce__` kept."""
    mpc = kind(**arguments)
    references = state.pop("references")
    mpc.__dict__.update(state)
    mpc._references = {id(entry[0]): entry for entry in references}
    return mpc


def _slice_of(owner: Task, name: str) -> slice:
    """Where the parameter ``name`` lies in the owner's flat array: each parameter is a view
    of a slice of that array (:mod:`qpik.parameters`)."""
    view, flat = owner.parameters[name], owner.bind()
    start = (view.ctypes.data - flat.ctypes.data) // flat.itemsize
    return slice(start, start + view.size)
