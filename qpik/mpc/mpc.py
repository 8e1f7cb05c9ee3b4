r"""``qpik.MPC``: the same tasks and constraints over a receding horizon.

A kinematic model predictive controller: states :math:`q_0..q_N`, inputs (joint rates)
:math:`\dot q_0..\dot q_{N-1}`, :math:`q_{k+1} = q_k + \Delta t\,\dot q_k`. Every task
with an error contributes :math:`\tfrac12 w\|e(q_k)\|^2` at stages 1..N (the terminal
stage times ``terminal_weight``), rate tasks (:class:`~qpik.tasks.DampingTask`, …)
their per-step terms on every input, and the joint limits hold on every stage
(:mod:`qpik.mpc.limits`, :mod:`qpik.mpc.condensed`). Priorities become weight ratios
(:data:`~qpik.mpc.stage.PRIORITY_RATIO` per level). A task's ``gain``,
``lm_damping`` and feed-forward twist belong to the per-step controller: the horizon itself decides how
fast an error closes, and :meth:`MPC.set_reference` tells it where targets go.

Methods:

- ``"rti"`` (default): the real-time iteration (Diehl et al.). One Gauss–Newton QP per
  step, linearised along the last plan shifted by one stage. When no collision row is in
  range and the input bounds imply every other row (far from the position limits, rates
  that cannot reach their limits within the horizon), the QP is a box-bounded LQ problem
  and is solved in O(N) by projected Newton with a Riccati recursion
  (:mod:`qpik.mpc.lq`, :mod:`qpik.mpc.riccati`; ``structured=False`` turns this off).
  Otherwise it is condensed onto the inputs and solved by a qpik backend (default
  qpOASES, hot-started from its last active set and factorisation: on this dense QP,
  replayed at N = 20, 0.48 ms against daqp's 1.28 and proxsuite's 0.57). Both are exact;
  ``last.structured`` says
  which ran. The dynamics and constraints are linear, so one QP per step is exact in
  all but the cost's curvature.
- ``"sqp"``: the same QPs iterated from the shifted plan until the inputs change by
  less than ``tolerance`` (Gauss–Newton SQP: it converges to the NLP's solution).
- ``"nlp"``: the full nonlinear program with ipopt (:mod:`qpik.mpc.nlp`), the reference.

With a horizon of one stage, ``"rti"`` is the per-step :class:`~qpik.Controller`
(same tasks, weights, position and velocity limits, gain ``None``): its cost is
the per-step QP's times :math:`\Delta t^2`.

Collision avoidance: each :class:`~qpik.constraints.CollisionAvoidance` adds, on every
stage, the distance rows of the pairs in range, linearised along the plan (at most
``rows_per_stage`` per stage and constraint; :mod:`qpik.mpc.collision_rows`); rti and
sqp only.

Infeasibility: when the constraints admit no plan (a rate limit lowered below the
current command, say), the rate-change and stopping rows and the collision rows past
the first stage are dropped for that step and ``last.relaxed`` is set; positions and
rates always hold. A command never leaves
the first stage's limits (a backend's tolerance-sized overshoot is projected back).
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from qpik._checks import joint_vector, positive, vector_fast
from qpik.constraints.base import Constraint
from qpik.constraints.collision_avoidance import CollisionAvoidance
from qpik.exceptions import ConcurrentUseError, InfeasibleError, InvalidInputError, SolverError
from qpik.mpc.collision_rows import HorizonCollision
from qpik.mpc.condensed import CondensedQP
from qpik.mpc.limits import horizon_limits
from qpik.mpc.lq import HorizonLQ
from qpik.mpc.nlp import HorizonNLP
from qpik.mpc.stage import StageModel
from qpik.robot import Robot
from qpik.solvers import make_solver
from qpik.tasks.base import Task

Method = Literal["rti", "sqp", "nlp"]
METHODS = ("rti", "sqp", "nlp")
_BOUND_TOL = 1e-6  # rad/s: largest backend overshoot of the first input's box that is projected back


@dataclass(frozen=True)
class Plan:
    """A predicted motion: ``q`` (N+1, n) from the current state, ``qd`` (N, n), ``t`` (N+1)
    the times of the states (s, from the MPC's clock)."""

    q: np.ndarray
    qd: np.ndarray
    t: np.ndarray


@dataclass
class MPCInfo:
    """What the last step did: the backend's ``status``, QP ``iterations`` summed over the
    step's QPs (or ipopt's), the ``qps`` solved and how many of them by the
    structure-exploiting path (``structured``, :mod:`qpik.mpc.lq`), the step's wall
    ``solve_time`` (s), the plan's ``cost`` (the horizon's objective, the Gauss–Newton
    model's for rti/sqp), whether rows were ``relaxed``, and the norm of each error
    task's error at the current state (``errors``, a copy)."""

    status: str = "not run"
    iterations: int = 0
    qps: int = 0
    structured: int = 0
    solve_time: float = 0.0
    cost: float = math.nan
    relaxed: bool = False
    errors: np.ndarray | None = None


Reference = Callable[[float], Any] | np.ndarray


class MPC:
    """Receding-horizon controller over ``horizon`` stages of ``dt`` seconds (see the
    module docstring). ``mpc.step(q)`` returns the first input :math:`\\dot q_0`;
    ``mpc.plan`` is the whole predicted motion; ``mpc.last`` what the step did."""

    def __init__(
        self,
        robot: Robot,
        tasks: Iterable[Task],
        constraints: Iterable[Constraint] = (),
        horizon: int = 20,
        dt: float = 0.01,
        method: Method = "rti",
        solver: str = "qpoases",
        terminal_weight: float = 1.0,
        regularization: float = 1e-9,
        max_iterations: int = 30,
        tolerance: float = 1e-9,
        rows_per_stage: int = 6,
        structured: bool = True,
    ) -> None:
        if not isinstance(robot, Robot):
            raise InvalidInputError(f"robot must be a qpik Robot, got {robot!r}")
        if not isinstance(horizon, int) or isinstance(horizon, bool) or horizon < 1:
            raise InvalidInputError(f"horizon must be an integer >= 1, got {horizon!r}")
        if method not in METHODS:
            raise InvalidInputError(f"method must be one of {METHODS}, got {method!r}")
        self.tasks, self.constraints = list(tasks), list(constraints)
        self._unready = list(self.tasks)  # tasks not yet seen ready (a target, once set, stays)
        self._shape = (robot.n,)
        self._idle = [True]  # the step's token (see step)
        if not self.tasks:
            raise InvalidInputError("an MPC needs at least one task")
        for task in self.tasks:
            if not isinstance(task, Task):
                raise InvalidInputError(f"tasks must be qpik tasks, got {task!r}")
        self.robot, self.horizon, self.method = robot, horizon, method
        self.dt = positive(dt, "dt")
        self.max_iterations = int(positive(max_iterations, "max_iterations"))
        self.tolerance = positive(tolerance, "tolerance")
        limits = horizon_limits(robot, self.constraints)
        self.stage = StageModel(
            robot, self.tasks, self.dt, horizon + 1, positive(regularization, "regularization")
        )
        if not isinstance(rows_per_stage, int) or isinstance(rows_per_stage, bool) or rows_per_stage < 1:
            raise InvalidInputError(f"rows_per_stage must be an integer >= 1, got {rows_per_stage!r}")
        self.collisions = [
            HorizonCollision(robot, c, horizon, self.dt, rows_per_stage)
            for c in self.constraints
            if isinstance(c, CollisionAvoidance)
        ]
        if self.collisions and method == "nlp":
            raise InvalidInputError("method='nlp' does not take CollisionAvoidance; use 'rti' or 'sqp'")
        self.condensed = CondensedQP(
            robot.n,
            horizon,
            self.dt,
            limits,
            positive(terminal_weight, "terminal_weight"),
            sum(c.rows for c in self.collisions),
        )
        self.solver = make_solver(solver)
        self.lq = HorizonLQ(robot.n, horizon, self.dt, limits) if structured else None
        self.stage.scale[1:, 0] = self.condensed.beta / self.dt**2
        self._nlp = HorizonNLP(self.stage, self.condensed) if method == "nlp" else None
        self._references: dict[int, tuple[Task, int, slice, Reference]] = {}
        self.last = MPCInfo()
        self.reset()

    # -- state -------------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the plan, the previous command (zero) and the clock (t = 0)."""
        n, N = self.robot.n, self.horizon
        self._inputs = np.zeros((N, n))
        self._states = np.zeros((N + 1, n))
        self._previous = np.zeros(n)
        self.time = 0.0
        self.solver.reset()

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
        one, the task's own target holds over the whole horizon."""
        index = next((i for i, o in enumerate(self.stage.owners) if o is task), None)
        if index is None or not any(t is task for t in self.tasks):
            raise InvalidInputError(f"{task!r} is not one of this MPC's tasks")
        if callable(targets):
            name, _ = task.stage_target(targets(self.time + self.dt))
            values: Reference = targets
        else:
            name, values = task.stage_targets(targets, self.horizon)
        self._references[id(task)] = (task, index, task._slices[name], values)

    def clear_reference(self, task: Task) -> None:
        """Back to the task's own target over the whole horizon."""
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
        :class:`~qpik.ConcurrentUseError` at once and changes nothing."""
        idle = self._idle  # one token: taking it is atomic, so two steps never overlap
        try:
            idle.pop()
        except IndexError:
            raise ConcurrentUseError(
                "MPC.step was called while another thread's step on this MPC was running; an MPC "
                "steps for one thread at a time: give each thread its own, or hold a lock around step"
            ) from None
        try:
            return self._step(q)
        finally:
            idle.append(True)

    def _step(self, q: Any) -> np.ndarray:
        q = vector_fast(q, self._shape, "q")
        if not math.isfinite(float(q @ q)):  # NaN or inf somewhere: say where
            joint_vector(q, self.robot.n)
        if self._unready:
            self._unready = [t for t in self._unready if not t.ready]
            if self._unready:
                raise InvalidInputError(f"{self._unready[0]!r} has no target yet: set it before step()")
        start = time.perf_counter()
        last = self.last
        last.iterations, last.qps, last.structured, last.relaxed = 0, 0, 0, False
        self._fill_parameters()
        guess = np.empty_like(self._inputs)  # the last plan shifted by one stage, then rest
        guess[:-1], guess[-1] = self._inputs[1:], 0.0
        inputs = self._solve_nlp(q, guess) if self._nlp is not None else self._solve_qps(q, guess)
        # a structured step's first input is inside its box by construction (the rate
        # change clipped, every other row implied); a dense one is checked and projected
        qd = inputs[0].copy() if last.structured else self._first(q, inputs[0])
        inputs[0] = qd
        self._inputs = inputs
        self._states = self._rollout(q, inputs, np.empty((self.horizon + 1, self.robot.n)))
        self._previous = qd.copy()
        self.time += self.dt
        last.solve_time = time.perf_counter() - start
        return qd.copy()

    def _rollout(self, q: np.ndarray, inputs: np.ndarray, states: np.ndarray) -> np.ndarray:
        """The states (N+1, n) the inputs (N, n) lead to from q, written into ``states``."""
        states[0] = q
        np.cumsum(inputs, axis=0, out=states[1:])
        states[1:] *= self.dt
        states[1:] += q
        return states

    def _linearise(self, q: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Evaluate the stages along the plan of ``inputs`` from ``q``; its states."""
        stage = self.stage
        states = self._rollout(q, inputs, stage.q)
        stage.qd_prev[0] = self._previous
        stage.qd_prev[1:] = inputs
        stage.trigger()
        self.last.errors = stage.errors[0].copy()  # stage 0 is the current state
        return states

    def _solve_qps(self, q: np.ndarray, guess: np.ndarray) -> np.ndarray:
        condensed, last = self.condensed, self.last
        inputs = guess
        rounds = 1 if self.method == "rti" else self.max_iterations
        for _ in range(rounds):
            states = self._linearise(q, inputs)
            new = self._solve_box(q, states, inputs)
            if new is None:
                condensed.update(q, self._previous, states, self.stage)
                new = self._solve_qp(q).reshape(inputs.shape)
                last.cost = condensed.model_cost(q, states, new, self.stage)
            change = float(np.max(np.abs(new - inputs)))
            inputs = new
            if change < self.tolerance:
                break
        return inputs

    def _solve_box(self, q: np.ndarray, states: np.ndarray, inputs: np.ndarray) -> np.ndarray | None:
        """The structure-exploiting path (:mod:`qpik.mpc.lq`): when no collision row is in
        range and the input bounds imply every other row; None otherwise, or when it
        does not converge."""
        lq, last = self.lq, self.last
        self._write_collisions(q, states, inputs)
        rows = self.condensed.qp.l[self.condensed.extra]
        if lq is None or not lq.usable or np.isfinite(rows).any() or not lq.implied(q, self._previous):
            return None
        solution = lq.solve(q, self._previous, inputs, self.stage)
        if solution is None:
            return None
        last.status, last.qps, last.structured = "optimal", last.qps + 1, last.structured + 1
        last.iterations += lq.box.iterations
        last.cost = solution[1]
        return solution[0]

    def _collision_blocks(self) -> Iterator[tuple[HorizonCollision, slice]]:
        """Each collision constraint and its block of the condensed QP's rows."""
        start = self.condensed.extra.start
        for collision in self.collisions:
            yield collision, slice(start, start + collision.rows)
            start += collision.rows

    def _write_collisions(self, q: np.ndarray, states: np.ndarray, inputs: np.ndarray) -> None:
        qp = self.condensed.qp
        for collision, block in self._collision_blocks():
            collision.write(q, states, inputs, qp.C[block], qp.l[block], qp.u[block])

    def _solve_qp(self, q: np.ndarray) -> np.ndarray:
        solver, last, qp = self.solver, self.last, self.condensed.qp
        try:
            U = solver.solve(qp)
        except InfeasibleError:
            self.condensed.relax(q)
            for collision, block in self._collision_blocks():
                collision.relax(qp.l[block])
            last.relaxed = True
            U = solver.solve(qp)
        last.status = solver.status
        last.iterations += solver.iterations
        last.qps += 1
        if not np.all(np.isfinite(U)) or U.shape != qp.g.shape:
            solver.reset()
            raise SolverError(f"{solver.name} returned no finite plan")
        return U

    def _solve_nlp(self, q: np.ndarray, guess: np.ndarray) -> np.ndarray:
        assert self._nlp is not None
        condensed, last = self.condensed, self.last
        self._linearise(q, guess)  # the bounds and the current errors
        condensed.update(q, self._previous, self.stage.q, self.stage)
        try:
            inputs = self._nlp.solve(q, self._previous, guess)
        except InfeasibleError:
            condensed.relax(q)
            last.relaxed = True
            inputs = self._nlp.solve(q, self._previous, guess)
        last.status, last.iterations, last.qps = self._nlp.status, self._nlp.iterations, 0
        last.cost = self._nlp.cost
        return inputs

    def _first(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The first input inside its box (rates, and the position after one step),
        a backend's tolerance-sized overshoot projected back."""
        lo, hi = self.condensed.first_box(q, self._previous, self.last.relaxed)
        inside = np.minimum(np.maximum(qd, lo), hi)
        if not float(np.max(np.abs(inside - qd))) <= _BOUND_TOL:
            self.solver.reset()
            raise SolverError(f"{self.solver.name} returned a first input outside its limits")
        return inside

    def __repr__(self) -> str:
        tasks = ", ".join(map(repr, self.tasks))
        return (
            f"MPC({self.robot!r}, tasks=[{tasks}], horizon={self.horizon}, dt={self.dt:g}, "
            f"method={self.method!r}, solver={self.solver.name!r})"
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
        the backend's tolerance (its workspace starts without a hot start)."""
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


def _restored(kind: type[MPC], arguments: dict[str, Any], state: dict[str, Any]) -> MPC:
    """An MPC from what :meth:`MPC.__reduce__` kept."""
    mpc = kind(**arguments)
    references = state.pop("references")
    mpc.__dict__.update(state)
    mpc._references = {id(entry[0]): entry for entry in references}
    return mpc
