r"""IK under arbitrary constraints: the per-step QP of :class:`qpik.Controller`, iterated.

Each iteration is one controller step with :math:`\Delta t = 1` s: a frame task with
gain 1/Δt (remove the whole error, with a Levenberg–Marquardt damping while it is
large) and a small damping, subject to :class:`~qpik.constraints.JointPositionLimits`
(so :math:`q + \dot q` stays inside the limits), a step of at most :data:`STEP` per joint
(:data:`CONSTRAINED_STEP` when other constraints are given, so that their linearisations
hold over the step) and those constraints, then :math:`q \leftarrow q + \dot q`. A result counts
only where every constraint lets the arm stand still (no row demands motion) and q lies
within every constraint's set (:meth:`~qpik.constraints.base.Constraint.violation`: a
q deep inside an obstacle's margin admits rest, as the rows there only stop it from
going deeper, and is no answer); an attempt that reaches a q where the constraints
admit no motion at all ends there, as a failed one. This is
Gauss–Newton with the constraints linearised at every iterate, so the solution
satisfies them (collision distances included) where the unconstrained methods can only
clip.
"""

from __future__ import annotations

import contextlib
import time
import weakref
from collections.abc import Sequence

import numpy as np

from qpik.constraints import JointPositionLimits, JointVelocityLimits
from qpik.constraints.base import Constraint
from qpik.controller import Controller
from qpik.exceptions import InfeasibleError, SolverError
from qpik.ik.iteration import Attempt
from qpik.ik.target import Target
from qpik.robot import Robot
from qpik.tasks import DampingTask, FrameTask, PositionTask
from qpik.tasks.pose_task import PoseTask

DAMPING = 1e-6
LM = 0.1  # the frame task's Levenberg–Marquardt damping: short steps while the error is large
STEP = 0.8  # rad (or m): the largest move of a joint in one iteration, under the limits only
# (measured on 400 UR5e and Panda targets: 0.2 rad needs a median 17 iterations to converge,
# 0.8 rad 8-9, a larger step no fewer)
CONSTRAINED_STEP = 0.2  # with other constraints (collision distances): short steps, so
# that their linearisations hold over each one


# per robot, frame, mode and constraints: the free controllers with their frame tasks (a
# solve takes one and gives it back; see qpik.ik.iteration)
_CACHE: weakref.WeakKeyDictionary[Robot, dict[tuple[object, ...], list[tuple[Controller, PoseTask]]]] = (
    weakref.WeakKeyDictionary()
)


class ConstrainedQP:
    name = "qp"

    def __init__(self, target: Target, tol: float, constraints: Sequence[Constraint]) -> None:
        self.target, self.tol = target, tol
        # keyed by the constraints' ids: the cached controller holds the objects themselves,
        # so an id in a key cannot be reused by another object while its entry lives
        key = (target.frame, target.position_only, *map(id, constraints))
        self._free = _CACHE.setdefault(target.robot, {}).setdefault(key, [])
        self.constraints = list(constraints)
        try:
            self.controller, self.task = self._free.pop()  # atomic: one solve per controller
        except IndexError:  # built once per solve at a time: a new target is a parameter
            self.controller, self.task = self._build(target)
        self.task.set_target(target.pose)

    def _build(self, target: Target) -> tuple[Controller, PoseTask]:
        """The controller of the module docstring and its frame task, with everything a
        first attempt would otherwise build on the clock built now (the constraints'
        measures of violation, the frame's kinematics, the first step's workspaces)."""
        constraints = self.constraints
        task = (PositionTask if target.position_only else FrameTask)(target.frame, lm_damping=LM)
        task.set_target(target.pose)
        limits = [c for c in constraints if isinstance(c, JointPositionLimits)] or [JointPositionLimits()]
        others = [c for c in constraints if not isinstance(c, JointPositionLimits)]
        step = JointVelocityLimits(CONSTRAINED_STEP if others else STEP)
        controller = Controller(target.robot, [task, DampingTask(DAMPING)], [*limits, step, *others])
        rest = target.clip(target.robot.q_neutral)
        target.errors(rest)
        self._inside(rest)
        with contextlib.suppress(InfeasibleError, SolverError):
            controller.step(rest, 1.0)
        controller.reset()
        return controller, task

    def release(self) -> None:
        """The solve is over: the controller serves the next one."""
        self._free.append((self.controller, self.task))

    def attempt(self, q: np.ndarray, deadline: float, max_iterations: int) -> Attempt:
        controller, lo, hi = self.controller, self.target.lo, self.target.hi
        controller.reset()
        q = self.target.start(q)
        for k in range(max_iterations):
            try:
                qd = controller.step(q, 1.0)
            except (InfeasibleError, SolverError):  # no way on from this q: the attempt ends here
                position, orientation = self.target.errors(q)
                return Attempt(q, k + 1, False, position, orientation)
            errors = controller.problem.errors  # the task errors at q (not copied, as `last` is)
            if errors.size and errors[0] <= 2.0 * self.tol and self._admits_rest():  # at q, before the step
                position, orientation = self.target.errors(q)
                if position <= self.tol and orientation <= self.tol and self._inside(q):
                    return Attempt(q, k, True, position, orientation)
            q = q + qd  # Robot.integrate with Δt = 1 (every joint is in R), unchecked: qd is finite
            np.minimum(np.maximum(q, lo, out=q), hi, out=q)  # the QP kept q + q̇ in them to its tolerance
            if time.perf_counter() > deadline or qd @ qd < 1e-28:
                break
        position, orientation = self.target.errors(q)
        converged = position <= self.tol and orientation <= self.tol
        if converged:
            try:
                controller.step(q, 1.0)  # the rows at the final q
            except (InfeasibleError, SolverError):
                converged = False
            else:
                converged = self._admits_rest() and self._inside(q)
        return Attempt(q, k + 1, converged, position, orientation)

    def _inside(self, q: np.ndarray) -> bool:
        """Whether q lies within every constraint's set, to the tolerance: rows that only
        stop a violation from growing (a q deep inside an obstacle's margin) admit rest
        there too, and such a q is no answer."""
        return all(c.violation(self.target.robot, q) <= self.tol for c in self.constraints)

    def _admits_rest(self) -> bool:
        """Whether the constraints, as the last step saw them, let the arm stand still
        (every row and bound holds at q): a q inside an obstacle's margin is no answer."""
        problem = self.controller.problem
        level = problem.levels[0].qp
        rows = bool(np.all(level.l <= 1e-9) and np.all(level.u >= -1e-9))
        return rows and bool(np.all(problem.lb <= 1e-9) and np.all(problem.ub >= -1e-9))
