"""QP backends behind one interface: ``"daqp"`` (default), ``"proxsuite"``, ``"osqp"``, ``"qpoases"``,
``"qpsolvers:<name>"``, and any backend registered with :func:`register_backend`.

A backend's module is imported when it is first asked for, so ``import qpik``
loads none of them. Every workspace :func:`make_solver` gives has DAQP, an exact
active-set method, as its referee: after a failure its backend does not call infeasible
(ProxQP out of iterations, quadprog's "not found"), DAQP says whether the constraints
admit any x at all, so that "no x exists" (:class:`~qpik.InfeasibleError`) is told from
"the backend failed on a problem that has one" (:class:`~qpik.SolverError`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from functools import partial

from qpik.exceptions import InvalidInputError
from qpik.solvers.base import QP, BackendError, QPSolver

_BUILTIN = {
    "daqp": ("qpik.solvers.daqp_solver", "DaqpSolver"),
    "proxsuite": ("qpik.solvers.proxsuite_solver", "ProxsuiteSolver"),
    "osqp": ("qpik.solvers.osqp_solver", "OsqpSolver"),
    "qpoases": ("qpik.solvers.qpoases_solver", "QpoasesSolver"),
}
_REGISTERED: dict[str, Callable[[], QPSolver]] = {}
_REFEREE = "daqp"
BACKENDS = tuple(_BUILTIN)
"""The backends qpik drives directly (besides ``"qpsolvers:<name>"``)."""


def register_backend(name: str, factory: Callable[[], QPSolver]) -> None:
    """Make ``solver=name`` create a workspace with ``factory()`` (a :class:`QPSolver`
    subclass, say): a custom backend, or a wrapper that injects faults in tests.

    Args:
        name: the backend's name, neither a built-in one nor ``"qpsolvers:..."``.
        factory: a callable of no arguments that returns a fresh :class:`QPSolver`.

    Raises:
        InvalidInputError: a name that is empty, built in or ``"qpsolvers:..."``, or a
            factory that is not callable.
    """
    if not isinstance(name, str) or not name or name in _BUILTIN or name.startswith("qpsolvers:"):
        raise InvalidInputError(f"cannot register a backend named {name!r}")
    if not callable(factory):
        raise InvalidInputError(f"factory must be callable, got {factory!r}")
    _REGISTERED[name] = factory


def unregister_backend(name: str) -> None:
    """Undo :func:`register_backend`: ``solver=name`` is unknown again (controllers already
    built keep their workspaces).

    Args:
        name: a name given to :func:`register_backend`.

    Raises:
        InvalidInputError: no backend of that name was registered.
    """
    if name not in _REGISTERED:
        raise InvalidInputError(f"no backend {name!r} was registered")
    del _REGISTERED[name]


def make_solver(name: str) -> QPSolver:
    """A fresh backend workspace for ``name``, refereed by DAQP (see the module docstring).

    Args:
        name: ``"daqp"``, ``"proxsuite"``, ``"osqp"``, ``"qpoases"``, ``"qpsolvers:<name>"``
            or a registered name.

    Returns:
        QPSolver: the workspace.

    Raises:
        InvalidInputError: an unknown name.
    """
    solver = _workspace(name)
    solver.referee = partial(_workspace, _REFEREE)  # (whose own failures have no referee)
    return solver


def _workspace(name: str) -> QPSolver:
    if not isinstance(name, str):
        raise InvalidInputError(f"solver must be a name, got {name!r}")
    if name.startswith("qpsolvers:"):
        from qpik.solvers.qpsolvers_solver import QpsolversSolver  # (loads qpsolvers: when asked for)

        return QpsolversSolver(name.partition(":")[2])
    if name in _REGISTERED:
        return _REGISTERED[name]()
    if name not in _BUILTIN:
        known = ", ".join([*_BUILTIN, *_REGISTERED])
        raise InvalidInputError(f"unknown solver {name!r}; choose one of {known} or 'qpsolvers:<name>'")
    module, cls = _BUILTIN[name]
    return getattr(importlib.import_module(module), cls)()  # type: ignore[no-any-return]


__all__ = [
    "BACKENDS",
    "QP",
    "BackendError",
    "QPSolver",
    "make_solver",
    "register_backend",
    "unregister_backend",
]
