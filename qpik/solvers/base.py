r"""The QP backend interface.

Every backend solves, with a persistent workspace reused from step to step,

.. math:: \min_x \tfrac12 x^T H x + g^T x \quad\text{s.t.}\quad lb \le x \le ub,\ \
          l \le C x \le u,\ \ A x = b

with ±inf marking a missing bound. The caller says which rows are equalities (``A``,
``b``); nothing is guessed from ``l == u``. A workspace is set up for the sizes
(n, rows of C, rows of A) of the first problem it sees and rebuilt whenever they
change.

Failure is never fatal: whatever a backend raises or returns (an exception, a
failed setup, an exit flag, no solution) becomes :class:`~qpik.SolverError` or
:class:`~qpik.InfeasibleError` with the backend's words, the workspace is dropped,
and the next :meth:`QPSolver.solve` sets it up from scratch. A failure the backend
does not call infeasible goes to a *referee*, another backend that is asked only whether
the constraints admit any x (:meth:`QPSolver.admits_solution`): when they admit nothing it
is an :class:`~qpik.InfeasibleError` too, whatever the failing backend's words were
(ProxQP's iteration limit, quadprog's "not found"). This module knows no backend by
name: :func:`qpik.solvers.make_solver` gives each workspace its referee.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from qpik.exceptions import InfeasibleError, QpikError, SolverError


@dataclass(slots=True)
class QP:
    """The data of one QP over n variables with r inequality rows and e equality rows
    (numpy arrays, usually views of a compiled problem's outputs, written in place; make a
    new QP when a size changes). ±inf marks a missing bound.

    Args:
        H: shape ``(n, n)``, symmetric positive definite.
        g: shape ``(n,)``.
        lb, ub: bounds on x, shape ``(n,)`` each.
        C: inequality rows, shape ``(r, n)``.
        l, u: their lower and upper values, shape ``(r,)`` each.
        A: equality rows, shape ``(e, n)``.
        b: their values, shape ``(e,)``.

    Attributes:
        sizes (tuple[int, int, int]): ``(n, r, e)``.
    """

    H: np.ndarray  # n×n, symmetric positive definite
    g: np.ndarray  # n
    lb: np.ndarray  # n
    ub: np.ndarray  # n
    C: np.ndarray  # r×n inequality rows
    l: np.ndarray  # r
    u: np.ndarray  # r
    A: np.ndarray  # e×n equality rows
    b: np.ndarray  # e
    sizes: tuple[int, int, int] = field(init=False)  # (n, r, e)

    def __post_init__(self) -> None:
        self.sizes = (self.g.size, self.l.size, self.b.size)

    def with_equalities(self, A: np.ndarray, b: np.ndarray) -> QP:
        """The same QP with other equality rows.

        Args:
            A: shape ``(e, n)``.
            b: shape ``(e,)``.

        Returns:
            QP: a new QP sharing the other arrays.
        """
        return replace(self, A=A, b=b)


class BackendError(Exception):
    """Raised inside a backend's ``QPSolver._solve`` with the backend's own status.

    Args:
        status: the backend's words.
        infeasible: the backend itself found the constraints infeasible.
    """

    def __init__(self, status: str, infeasible: bool = False) -> None:
        super().__init__(status)
        self.status = status
        self.infeasible = infeasible


class LimitReachedError(Exception):
    """Raised by :meth:`QPSolver.solve` when a limit set by :meth:`QPSolver.limit` stopped
    the backend before its optimum: there is no solution, and the workspace is kept (a
    warm-started backend goes on from where it stopped).

    Args:
        status: the backend's words.
    """

    def __init__(self, status: str) -> None:
        super().__init__(status)
        self.status = status


class QPSolver(ABC):
    """One backend workspace.

    Attributes:
        name (str): the backend's name.
        status (str): the last solve's status.
        iterations (int): the last solve's iteration count.
        solve_time (float): the last solve's time as the backend measures it, s.
        referee: a callable that makes the backend judging this one's failures (a fresh
            workspace each time), or None; :func:`qpik.solvers.make_solver` sets it.
    """

    name: str = "abstract"

    def __init__(self) -> None:
        self.status = "not run"
        self.iterations = 0
        self.solve_time = 0.0
        self.referee: Callable[[], QPSolver] | None = None
        self._sizes: tuple[int, int, int] | None = None

    def solve(self, qp: QP) -> np.ndarray:
        """The minimiser; raises :class:`~qpik.InfeasibleError` or :class:`~qpik.SolverError`
        (never a backend's own exception), after which the workspace starts afresh. The
        caller checks that the result has n finite values inside the bounds (the controller
        does it in one compiled call) and calls :meth:`reset` when it has not.

        Args:
            qp: the problem.

        Returns:
            numpy.ndarray: the minimiser x, shape ``(n,)``.

        Raises:
            InfeasibleError: the constraints admit no x (as the backend or the referee says).
            SolverError: any other failure of the backend.
            LimitReachedError: a limit of :meth:`limit` stopped the backend first.
        """
        fresh = qp.sizes != self._sizes
        if fresh:
            self.reset()
        try:
            x = self._solve(qp, fresh)
        except LimitReachedError as stopped:
            self.status = stopped.status
            if fresh:
                self._sizes = qp.sizes
            raise
        except BackendError as failure:
            self.status = failure.status
            self.reset()
            message = f"{self.name} reports {failure.status}"
            if failure.infeasible:
                raise InfeasibleError(message + ": the constraints admit no joint velocity") from None
            referee = None if self.referee is None else self.referee()
            if referee is not None and referee.admits_solution(qp) is False:
                raise InfeasibleError(
                    f"{message}; {referee.name} confirms that the constraints admit no joint velocity"
                ) from None
            raise SolverError(message) from None
        except QpikError:
            self.reset()
            raise
        except Exception as exc:  # anything a backend raises: reported, and the next solve starts afresh
            self.status = f"raised {type(exc).__name__}"
            self.reset()
            raise SolverError(f"{self.name} raised {type(exc).__name__}: {exc}") from exc
        if fresh:
            self._sizes = qp.sizes
        return x

    def limit(self, iterations: int | None = None, seconds: float | None = None) -> bool:
        """Stop later solves after ``iterations`` or ``seconds`` of the backend's own work
        (None: no limit), raising :class:`LimitReachedError`; whether this backend can. The
        base cannot.

        Args:
            iterations: the most iterations of one solve.
            seconds: the most seconds of one solve, as the backend measures it.

        Returns:
            bool: whether later solves obey the limits.
        """
        return False

    def use_rows(self, count: int | None = None) -> bool:
        """Later solves may read the first ``count`` rows of C alone (None: all); whether
        this backend does. The caller keeps the other rows at ±inf, so that a backend that
        reads them all solves the same problem. The base reads them all.

        Args:
            count: the rows in use.

        Returns:
            bool: whether later solves read only those.
        """
        return count is None

    def admits_solution(self, qp: QP) -> bool | None:
        r"""True when some x satisfies qp's bounds, rows and equalities, False when none does,
        None when this backend cannot tell. It solves, in this workspace,

        .. math:: \min_x \tfrac12 \|x\|^2 \quad\text{s.t. qp's bounds, rows and equalities,}

        so the verdict is as exact as the backend's infeasibility detection (an active-set
        method's dual finds the contradiction).

        Args:
            qp: the problem whose constraints are judged (its H and g are not used).

        Returns:
            bool | None: the verdict.
        """
        n = qp.g.size
        probe = QP(np.eye(n), np.zeros(n), qp.lb, qp.ub, qp.C, qp.l, qp.u, qp.A, qp.b)
        try:
            self.solve(probe)
        except InfeasibleError:
            return False
        except QpikError:
            return None
        return True

    @abstractmethod
    def _solve(self, qp: QP, fresh: bool) -> np.ndarray:
        """Set the workspace up (``fresh``) or update it, solve, set ``status``,
        ``iterations`` and ``solve_time``; raise :class:`BackendError` on a failed verdict."""

    def reset(self) -> None:
        """Drop the workspace: the next solve sets it up from scratch."""
        self._sizes = None

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"
