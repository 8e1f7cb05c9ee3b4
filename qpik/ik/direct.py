r"""The notes' direct search (§2): minimise :math:`\|T_d - T(q)\|_F^2` over q within the
joint limits with a general optimiser (scipy's L-BFGS-B, the gradient by CasADi).

Kept as the baseline the notes warn about: the Frobenius distance mixes metres and
rotation entries, its landscape has flat regions and local minima, and a quasi-Newton
method needs many iterations where the Jacobian methods need a few.
"""

from __future__ import annotations

import time
import weakref
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from qpik.compiled import CompiledFunction, dense_function
from qpik.ik.iteration import Attempt
from qpik.ik.target import Target
from qpik.robot import Robot

# per robot, frame and mode: the first function built, and the free ones (a solve takes
# one and gives it back, so that solves in several threads never share buffers)
_CACHE: weakref.WeakKeyDictionary[
    Robot, dict[tuple[str, bool], tuple[CompiledFunction, list[CompiledFunction]]]
] = weakref.WeakKeyDictionary()


class DirectSearch:
    name = "direct"

    def __init__(self, target: Target, tol: float, constraints: Sequence[Any] = ()) -> None:
        self.target, self.tol = target, tol  # (constraints: only method "qp" takes them)
        robot = target.robot
        key = (target.frame, target.position_only)
        cache = _CACHE.setdefault(robot, {})
        entry = cache.get(key)
        if entry is None:
            q, T = robot.symbolic.q, ca.SX.sym("target", 16)
            pose, goal = robot.symbolic.pose(target.frame), ca.reshape(T, 4, 4).T
            gap = goal[:3, 3] - pose[:3, 3] if target.position_only else (goal - pose)[:3, :]
            f = ca.sumsqr(gap)
            function = dense_function(
                f"ik_direct_{robot.name}_{target.frame}", [q, T], {"f": f, "g": ca.gradient(f, q)}
            )
            first = CompiledFunction(function, jit=robot.jit)
            entry = cache.setdefault(key, (first, [first]))
            _warm_up(target)
        prototype, self._free = entry
        try:
            self.call = self._free.pop()  # atomic: no two solves share the buffers
        except IndexError:
            self.call = prototype.clone()
        self.call.inputs[1][...] = target.T
        self._q = self.call.inputs[0]
        self._f, self._g = self.call.outputs["f"], self.call.outputs["g"][:, 0]

    def release(self) -> None:
        """The solve is over: its buffers serve the next one."""
        self._free.append(self.call)

    def _cost_and_gradient(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        self._q[...] = q
        self.call.trigger()
        return float(self._f.item()), self._g.copy()

    def attempt(self, q: np.ndarray, deadline: float, max_iterations: int) -> Attempt:
        from scipy.optimize import minimize  # imported when first used: `import qpik` stays light

        bounds = list(zip(self.target.lo, self.target.hi, strict=True))

        def out_of_time(_: object) -> None:
            if time.perf_counter() > deadline:
                raise StopIteration

        result = minimize(
            self._cost_and_gradient,
            self.target.start(q),
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            callback=out_of_time,
            options={"maxiter": max_iterations, "ftol": 1e-20, "gtol": 1e-14},
        )
        q = self.target.clip(result.x)
        position, orientation = self.target.errors(q)
        converged = position <= self.tol and orientation <= self.tol
        return Attempt(q, int(result.nit), converged, position, orientation)


def _warm_up(target: Target) -> None:
    """What the first attempt would otherwise spend on the clock: scipy's optimiser
    imported, the frame's kinematics compiled (the errors of the result)."""
    import scipy.optimize  # noqa: F401

    target.errors(target.robot.q_neutral)
