"""``qpik.solve_ik``: which q puts a frame at a pose, by any of the notes' methods, with
restarts from random seeds until success or timeout."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from qpik._checks import integer, positive, vector_fast
from qpik.constraints.base import Constraint
from qpik.exceptions import InvalidInputError
from qpik.ik.direct import DirectSearch
from qpik.ik.dls import DampedLeastSquares
from qpik.ik.iteration import Attempt
from qpik.ik.newton import IteratedJacobian
from qpik.ik.qp import ConstrainedQP
from qpik.ik.result import IKResult
from qpik.ik.target import Target
from qpik.robot import Robot

MAX_RESTARTS = 100  # without a time limit, unless restarts= says how many


class Solver(Protocol):
    """One IK solve's workspace: attempts from given starts, then released."""

    def attempt(self, q: np.ndarray, deadline: float, max_iterations: int) -> Attempt: ...

    def release(self) -> None: ...


@dataclass(frozen=True)
class IKMethod:
    """An entry of the IK registry: ``make(target, tol, constraints)`` builds the
    :class:`Solver` of one solve; ``iterations`` is an attempt's default iteration budget;
    ``checks_target``: its first compiled call refuses a target with a NaN or an inf
    itself (otherwise :func:`solve_ik` checks it first); ``takes_constraints``: it
    enforces constraints beyond the joint limits."""

    make: Callable[[Target, float, Sequence[Constraint]], Solver]
    iterations: int
    checks_target: bool = False
    takes_constraints: bool = False


_REGISTRY: dict[str, IKMethod] = {
    "dls": IKMethod(DampedLeastSquares, iterations=25, checks_target=True),
    "newton": IKMethod(IteratedJacobian, iterations=30, checks_target=True),
    "qp": IKMethod(ConstrainedQP, iterations=30, takes_constraints=True),
    "direct": IKMethod(DirectSearch, iterations=500),
}
METHODS = tuple(_REGISTRY)
"""The IK methods qpik ships (:func:`register_method` adds others)."""


def register_method(name: str, method: IKMethod) -> None:
    """Make ``solve_ik(..., method=name)`` (and the batch's) solve with ``method``."""
    if not isinstance(name, str) or not name or name in METHODS:
        raise InvalidInputError(f"cannot register an IK method named {name!r}")
    if not isinstance(method, IKMethod):
        raise InvalidInputError(f"method must be an IKMethod, got {method!r}")
    _REGISTRY[name] = method


def unregister_method(name: str) -> None:
    """Undo :func:`register_method`: ``method=name`` is unknown again."""
    if name in METHODS or name not in _REGISTRY:
        raise InvalidInputError(f"no IK method {name!r} was registered")
    del _REGISTRY[name]


def solve_ik(
    robot: Robot,
    target: Any,
    frame: str | None = None,
    q0: Any = None,
    method: str = "dls",
    position_only: bool = False,
    tol: float = 1e-5,
    max_iterations: int | None = None,
    timeout: float | None = 5e-3,
    restarts: bool | int = True,
    seed: int | None = None,
    constraints: Sequence[Constraint] | None = None,
) -> IKResult:
    """A configuration q that puts ``frame`` (default the tip) at the 4×4 pose ``target``.

    Starts from ``q0`` (default the robot's neutral configuration, clipped to the limits)
    and, when an attempt fails and ``restarts`` is on, from random configurations within
    the limits (``seed`` makes them reproducible) until one succeeds or ``timeout``
    seconds have passed; ``restarts`` may also be a number (at most that many), and
    ``timeout=None`` drops the time limit (then at most :data:`MAX_RESTARTS` restarts
    unless a number is given): with both, a solve does not depend on the machine's speed.
    Success: position error ≤ ``tol`` (m) and orientation error ≤ ``tol`` (rad; not
    checked with ``position_only``). The returned q is always within
    the limits; an unreachable pose gives ``success=False`` with the best q found.
    ``method``: ``"dls"`` (:mod:`qpik.ik.dls`, the default), ``"newton"``
    (:mod:`qpik.ik.newton`), ``"qp"`` (:mod:`qpik.ik.qp`, the only one that takes
    ``constraints``), ``"direct"`` (:mod:`qpik.ik.direct`) or one added with
    :func:`register_method`. (Twelve parameters: the public API's, as DESIGN gives it.)

    Args:
        robot: the robot.
        target: the 4×4 target pose in the world frame (m); with ``position_only`` its
            rotation is ignored.
        frame: the frame to place (default the tip).
        q0: the first start, shape ``(n,)`` (rad or m).
        method: ``"dls"``, ``"newton"``, ``"qp"``, ``"direct"`` or a registered name.
        position_only: reach the position alone.
        tol: > 0, the success tolerance, m for position and rad for orientation.
        max_iterations: the iteration budget of one attempt (default the method's).
        timeout: the wall-time budget of all attempts, s, or None for none.
        restarts: True, False, or the largest number of restarts.
        seed: the seed of the random restarts.
        constraints: more constraints, for ``method="qp"`` only.

    Returns:
        IKResult: the configuration and how the solve went.

    Raises:
        InvalidInputError: not a robot, an unknown method, constraints with a method other
            than ``"qp"``, a bad target or start (wrong shape, NaN or inf), or a bad option.
        FrameNotFoundError: ``frame`` is not one of the robot's frames.
    """
    if not isinstance(robot, Robot):
        raise InvalidInputError(f"robot must be a qpik Robot, got {robot!r}")
    entry = _method(method, constraints)
    tol = positive(tol, "tol")
    limit = _restarts(restarts, timeout)
    budget_time = math.inf if timeout is None else positive(timeout, "timeout")
    budget = entry.iterations if max_iterations is None else int(positive(max_iterations, "max_iterations"))
    # every method refuses a NaN or an inf anywhere in the target or q0 before it iterates
    # (an InvalidInputError): here, or in its own first compiled call
    goal = Target(robot, target, frame, position_only, checked=not entry.checks_target)
    q = robot.q_neutral if q0 is None else vector_fast(q0, (robot.n,), "q0")  # each attempt clips it
    solver = entry.make(goal, tol, constraints or ())
    try:
        # the clock starts once the method is built (compiled, or loaded, and warmed up):
        # a first solve's compilation counts neither against the timeout nor in the time
        start = time.perf_counter()
        best, iterations, attempts = _attempts(solver, goal, q, start + budget_time, budget, limit, seed)
        elapsed = time.perf_counter() - start
    finally:
        solver.release()
    return IKResult(
        best.q,  # every method keeps q within the limits
        bool(best.converged),
        iterations,
        attempts,
        best.position_error,
        best.orientation_error,
        elapsed,
        method,
    )


def _method(name: str, constraints: Sequence[Constraint] | None) -> IKMethod:
    """The registry's entry ``name``, checked to take the ``constraints`` given."""
    entry = _REGISTRY.get(name) if isinstance(name, str) else None
    if entry is None:
        raise InvalidInputError(f"method must be one of {tuple(_REGISTRY)}, got {name!r}")
    if constraints and not entry.takes_constraints:
        takers = " or ".join(repr(key) for key, found in _REGISTRY.items() if found.takes_constraints)
        raise InvalidInputError(f"only method={takers} takes constraints; {name!r} enforces the joint limits")
    return entry


def _attempts(
    solver: Solver,
    goal: Target,
    q: np.ndarray,
    deadline: float,
    budget: int,
    limit: float,
    seed: int | None,
) -> tuple[Attempt, int, int]:
    """Attempts from ``q``, then from random seeds, until one converges, ``limit`` restarts
    were made or the clock passes ``deadline``: the best attempt, the iterations of all and
    the restarts."""
    rng: np.random.Generator | None = None  # made on the first restart (costly next to a solve)
    best: Attempt | None = None
    iterations, attempts = 0, 0
    while True:
        result = solver.attempt(q, deadline, budget)
        iterations += result.iterations
        if best is None or max(result.position_error, result.orientation_error) < max(
            best.position_error, best.orientation_error
        ):
            best = result
        if result.converged or attempts >= limit or time.perf_counter() > deadline:
            return best, iterations, attempts
        attempts += 1
        rng = np.random.default_rng(seed) if rng is None else rng
        q = goal.seed(rng)


def _restarts(restarts: bool | int, timeout: float | None) -> float:
    """How many restarts at most."""
    if isinstance(restarts, bool):
        return (math.inf if timeout is not None else MAX_RESTARTS) if restarts else 0
    return integer(restarts, "restarts (True, False or a count)")
