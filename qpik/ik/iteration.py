"""The loop every iterative IK method shares: one compiled call per iteration, Python only
looping.

A method gives an SX step (:meth:`IterativeMethod.step`) from ``q`` and a damping scale
``mu`` to the next ``q`` (within the limits) and ``mu``, and the step's size; this class
adds the errors at ``q``, compiles the whole iteration once per robot, frame and mode,
binds its buffers, and runs attempts: call, stop when the errors at ``q`` are within
tolerance (or the step vanished, or time is up), else move to the next ``q``. With a C
compiler the same loop runs in C (:mod:`qpik.ik.attempt_loop`): one call per attempt.

An iteration's buffers serve one solve at a time: each robot, frame and mode keeps a free
list of them, a solve takes one (a clone of the first, on the same compiled code, when
another thread's solve holds every one) and gives it back when it ends.
"""

from __future__ import annotations

import time
import weakref
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from qpik._checks import RIGID_TOL, rigid_transform, rigidity_error
from qpik.compiled import CompiledFunction, dense_function
from qpik.exceptions import InvalidInputError
from qpik.ik.attempt_loop import Workspace, native_loop
from qpik.ik.target import Target, symbolic_error
from qpik.robot import Robot

# per robot, method, frame and mode: the first iteration built, and the free ones
_CACHE: weakref.WeakKeyDictionary[Robot, dict[tuple[str, str, bool], tuple[_Iteration, list[_Iteration]]]] = (
    weakref.WeakKeyDictionary()
)
_STALLED = 1e-14  # rad: a step this small ends an attempt
_BAD_START, _BAD_TARGET = -1, -2  # what the C loop returns for a start or a target it refuses


def _reject(target: Target) -> None:
    """Raise the named error for a target the iteration found not rigid (or not finite)."""
    rigid_transform(target.pose, "target")
    raise InvalidInputError(f"target is not a rigid transform:\n{target.pose}")  # (at the tolerance's edge)


class Attempt:
    """The end of one attempt: ``q``, ``iterations``, whether it ``converged`` and its errors."""

    __slots__ = ("converged", "iterations", "orientation_error", "position_error", "q")

    def __init__(
        self, q: np.ndarray, iterations: int, converged: bool, position: float, orientation: float
    ) -> None:
        self.q, self.iterations, self.converged = q, iterations, converged
        self.position_error, self.orientation_error = position, orientation


class _Iteration:
    """One method's compiled iteration for one robot, frame and mode, with its buffers
    (a :class:`~qpik.ik.attempt_loop.Workspace`) and, with a C compiler, its loop in C."""

    def __init__(self, function: ca.Function, robot: Robot) -> None:
        workspace = Workspace(robot.n)
        call = CompiledFunction(function, jit=robot.jit, inputs=workspace.inputs)
        self._bind(
            workspace, call, native_loop(function, workspace) if call.mode == "compiled" else None, robot
        )

    def clone(self, robot: Robot) -> _Iteration:
        """The same compiled iteration (and C loop, which keeps its state on its stack) with
        buffers of its own."""
        twin = object.__new__(_Iteration)
        workspace = Workspace(robot.n)
        twin._bind(workspace, self.call.clone(workspace.inputs), self.native, robot)
        return twin

    def _bind(self, workspace: Workspace, call: CompiledFunction, native: Any, robot: Robot) -> None:
        self.workspace, self.call, self.native = workspace, call, native
        self.q, self.T, lo, hi, self.mu = call.inputs
        lo[...], hi[...] = robot.q_min, robot.q_max  # read-only on the robot: written once
        out = call.outputs
        self.out = (out["q"][:, 0], out["mu"][:, 0], out["p"][:, 0], out["R"][:, 0], out["step"][:, 0])
        self.rigid = out["rigid"][:, 0]

    def run(self, target: Target, q: np.ndarray, tol: float, deadline: float, max_iterations: int) -> Attempt:
        """Iterate from ``q`` (clipped to the limits) until converged, stalled, out of
        iterations or past ``deadline`` (a ``time.perf_counter`` value)."""
        q_in, mu_in = self.q, self.mu
        self.T[...] = target.T
        if self.native is not None:
            q_in[...] = q  # clipped, and checked finite, in C
            workspace = self.workspace
            workspace.settings(tol, _STALLED, max_iterations, deadline)
            k = self.native(workspace.address)
            if k == _BAD_START:
                target.start(q)  # raises, naming the bad start
            if k == _BAD_TARGET:
                _reject(target)
            converged, p_end, R_end = workspace.result()
            return Attempt(q_in.copy(), k, converged, p_end, R_end)
        trigger, clock = self.call.trigger, time.perf_counter
        q_next, mu_next, p, R, size = self.out
        q_in[...] = target.start(q)
        mu_in[0] = 1.0
        k = 0
        while True:
            trigger()
            if k == 0 and not self.rigid[0] <= RIGID_TOL**2:
                _reject(target)
            if p[0] <= tol and R[0] <= tol:
                return Attempt(q_in.copy(), k, True, float(p[0]), float(R[0]))
            k += 1
            if k > max_iterations or size[0] < _STALLED or clock() > deadline:
                return Attempt(q_in.copy(), k - 1, False, float(p[0]), float(R[0]))
            q_in[...] = q_next
            mu_in[0] = mu_next[0]


class IterativeMethod(ABC):
    """Base of the methods that iterate a compiled step (``"dls"``, ``"newton"``)."""

    name = "abstract"

    def __init__(self, target: Target, tol: float, constraints: Sequence[Any] = ()) -> None:
        self.target, self.tol = target, tol  # (constraints: only method "qp" takes them)
        robot = target.robot
        key = (self.name, target.frame, target.position_only)
        cache = _CACHE.setdefault(robot, {})
        entry = cache.get(key)
        if entry is None:
            q, T, e, A = symbolic_error(robot, target.frame, target.position_only)
            lo, hi, mu = ca.SX.sym("lo", robot.n), ca.SX.sym("hi", robot.n), ca.SX.sym("mu")
            error = ca.Function("error", [q, T], [e, A])
            q_next, mu_next, size = self.step(robot, error, q, T, lo, hi, mu)
            outputs = {
                "q": q_next,
                "mu": mu_next,
                "p": ca.norm_2(e[:3]),
                "R": ca.norm_2(e[3:]) if e.numel() > 3 else ca.SX(0.0),
                "step": size,
                # the target's own check, on the first call: a NaN or an inf anywhere makes it
                # inf (CasADi simplifies 0 * sum(T) to 0, so the test is a comparison)
                "rigid": rigidity_error(T) + ca.if_else(ca.fabs(ca.sum1(T)) < ca.inf, 0.0, ca.inf),
            }
            function = dense_function(
                f"ik_{self.name}_{robot.name}_{target.frame}", [q, T, lo, hi, mu], outputs
            )
            first = _Iteration(function, robot)
            entry = cache.setdefault(key, (first, [first]))
        prototype, self._free = entry
        try:
            self._iteration = self._free.pop()  # atomic: no two solves get the same buffers
        except IndexError:
            self._iteration = prototype.clone(robot)

    def release(self) -> None:
        """The solve is over: its buffers serve the next one."""
        self._free.append(self._iteration)

    @abstractmethod
    def step(
        self, robot: Robot, error: ca.Function, q: ca.SX, T: ca.SX, lo: ca.SX, hi: ca.SX, mu: ca.SX
    ) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``(next q within [lo, hi], next mu, size of the step)`` as SX; ``error(q, T)`` gives
        the error and its task matrix at any q."""

    def attempt(self, q: np.ndarray, deadline: float, max_iterations: int) -> Attempt:
        """Iterate from ``q`` (clipped to the limits) until converged, stalled, out of
        iterations or past ``deadline`` (a ``time.perf_counter`` value)."""
        return self._iteration.run(self.target, q, self.tol, deadline, max_iterations)
