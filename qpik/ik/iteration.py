"""The loop every iterative IK method shares: one compiled call per iteration, Python only
looping.

A method gives an SX step (:meth:`IterativeMethod.step`) from ``q`` and a damping scale
``mu`` to the next ``q`` (within the limits) and ``mu``, and the step's size; this class
adds the errors at ``q``, compiles the whole iteration once per robot, frame and mode,
binds its buffers, and runs attempts: call, stop when the errors at ``q`` are within
tolerance (or the step vanished, or time is up), else move to the next ``q``.
"""

from __future__ import annotations

import time
import weakref
from abc import ABC, abstractmethod

import casadi as ca
import numpy as np

from qpik.compiled import CompiledFunction, dense_function
from qpik.ik.target import Target, symbolic_error
from qpik.robot import Robot

_CACHE: weakref.WeakKeyDictionary[Robot, dict[tuple[str, str, bool], CompiledFunction]] = (
    weakref.WeakKeyDictionary()
)
_STALLED = 1e-14  # rad: a step this small ends an attempt


class Attempt:
    """The end of one attempt: ``q``, ``iterations``, whether it ``converged`` and its errors."""

    __slots__ = ("converged", "iterations", "orientation_error", "position_error", "q")

    def __init__(
        self, q: np.ndarray, iterations: int, converged: bool, position: float, orientation: float
    ) -> None:
        self.q, self.iterations, self.converged = q, iterations, converged
        self.position_error, self.orientation_error = position, orientation


class IterativeMethod(ABC):
    """Base of the methods that iterate a compiled step (``"dls"``, ``"newton"``)."""

    name = "abstract"

    def __init__(self, target: Target, tol: float) -> None:
        self.target, self.tol = target, tol
        robot = target.robot
        key = (self.name, target.frame, target.position_only)
        cache = _CACHE.setdefault(robot, {})
        if key not in cache:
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
            }
            function = dense_function(
                f"ik_{self.name}_{robot.name}_{target.frame}", [q, T, lo, hi, mu], outputs
            )
            cache[key] = CompiledFunction(function, jit=robot.jit)
        self.call = cache[key]
        self._q, T_in, lo_in, hi_in, self._mu = self.call.inputs
        T_in[...], lo_in[...], hi_in[...] = target.T, target.lo, target.hi
        out = self.call.outputs
        self._out = (out["q"][:, 0], out["mu"][:, 0], out["p"][:, 0], out["R"][:, 0], out["step"][:, 0])

    @abstractmethod
    def step(
        self, robot: Robot, error: ca.Function, q: ca.SX, T: ca.SX, lo: ca.SX, hi: ca.SX, mu: ca.SX
    ) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``(next q within [lo, hi], next mu, size of the step)`` as SX; ``error(q, T)`` gives
        the error and its task matrix at any q."""

    def attempt(self, q: np.ndarray, deadline: float, max_iterations: int) -> Attempt:
        """Iterate from ``q`` (within the limits) until converged, stalled, out of
        iterations or past ``deadline`` (a ``time.perf_counter`` value)."""
        q_in, mu_in, trigger, tol, clock = self._q, self._mu, self.call.trigger, self.tol, time.perf_counter
        q_next, mu_next, p, R, size = self._out
        q_in[...] = q
        mu_in[0] = 1.0
        k = 0
        while True:
            trigger()
            if p[0] <= tol and R[0] <= tol:
                return Attempt(q_in.copy(), k, True, float(p[0]), float(R[0]))
            k += 1
            if k > max_iterations or size[0] < _STALLED or clock() > deadline:
                return Attempt(q_in.copy(), k - 1, False, float(p[0]), float(R[0]))
            q_in[...] = q_next
            mu_in[0] = mu_next[0]
