r"""The task contract: a task is its error; the base class turns it into a QP term.

A task defines its error :math:`e(q)` (target minus current, m values, a CasADi
expression in ``ctx.q`` and its parameters) in :meth:`Task.error`. The base class
makes of it the least-squares term of the per-step QP

.. math:: \| W^{1/2} (A\,\dot q - b) \|^2 + \lambda \|\dot q\|^2,
   \qquad A = -\frac{\partial e}{\partial q},\quad b = \dot x_{ff} + \gamma\, e,
   \quad \lambda = \mu\,\ell\,\|W^{1/2} e\|

for every task alike: :math:`W` = ``weight`` (one value, or one per error row),
:math:`\gamma` = ``gain`` in 1/s (the notes' drift-correction gain, §4.4.2; ``None``
means :math:`1/\Delta t`, removing the whole error in one step), :math:`\mu` =
``lm_damping`` (Levenberg–Marquardt: keeps rates small while the error is large,
e.g. when the target is out of reach; :math:`\ell` = :data:`LM_LEVER`) and
:math:`\dot x_{ff}` the optional feed-forward rate of the error
(:meth:`Task.feedforward`, default 0).

:math:`A` comes from CasADi's automatic differentiation unless the task gives an
exact one in :meth:`Task.jacobian` (``FrameTask`` does: it is a few times cheaper).
The MPC evaluates the same ``error`` at every stage of its horizon.

A new task is ten lines::

    class PointDown(qpik.tasks.Task):
        \"\"\"Keep the tool's z axis pointing down: e = (0, 0, -1) - R(q) e_z.\"\"\"
        def error(self, ctx):
            return ca.DM([0, 0, -1]) - ctx.chain.pose(ctx.robot.tip)[:3, 2]

Parameters (targets, extra weights) are declared in ``__init__``, after
``super().__init__(...)``, with ``self.parameter(name, value)`` and read while building
as ``ctx.params[name]``; the base class's own are ``weight``, ``gain`` and ``lm_damping``
(declaring one of them again, or any before ``super().__init__``, raises
:class:`~qpik.InvalidInputError`);
:meth:`Task.evaluate` gives the numeric A, b, weight and error at any q, to debug a task.

Terms that are not the error of a configuration (minimum-norm rates, a gradient
to climb) derive from :class:`RateTask`: they give A and b directly, have no gain
and no error, and the MPC applies them to every stage's joint rates.
"""

from __future__ import annotations

import weakref
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from qpik._checks import finite_array, integer, joint_vector, owner_name, positive
from qpik.context import BuildContext
from qpik.exceptions import InvalidInputError
from qpik.parameters import GainParameter, Parametrized, ScalarParameter, gain_symbol
from qpik.robot import Robot

LM_LEVER = 0.85
r""":math:`\ell` in m, the lever arm of the Levenberg–Marquardt damping
:math:`\lambda = \mu\,\ell\,\|W^{1/2}e\|`. The Gauss–Newton model of a step leaves out
the curvature of the residual, :math:`\sum_i W_i e_i \nabla^2 e_i`, of size
:math:`\|e\|` times the distance from the joints to the hand; where the error cannot
be removed (a target out of reach, the arm stretched towards it, the Jacobian's
smallest singular value near 0) that term is the whole curvature along the stretched
direction, and a step damped by less than about half of it overshoots and flips sign
at the next one. A damping linear in the error matches it at every distance: the
earlier :math:`\mu\, e^TWe` was too small while a target had just left the reach
(a target drifting outward at 5 cm/s set the UR5e, the Panda and the iiwa14 chattering
between their velocity limits, 90–400 sign changes a second) and, at 3 m, larger than
needed by the distance in metres, which slowed the last approach (the UR5e, 3 m
straight up, still moved at 0.02 rad/s 3 s after getting as close as it can; now at
5e-4). On the built-in arms and the UR5 and Panda URDFs of example-robot-data the
drifting target chatters again below :math:`\ell \approx 0.7` (the Panda with its
posture at priority 1); near a target, where :math:`\|e\|` is small, the damping costs
little."""


@dataclass(frozen=True)
class TaskObjective:
    r"""A task's symbolic QP term for m error rows and n joints.

    Attributes:
        A (casadi.SX): the task matrix, m×n.
        b (casadi.SX): the desired value of ``A @ qd``, m×1 (m/s or rad/s per row).
        weight (casadi.SX): the per-row weights W, m×1.
        damping (casadi.SX): the Levenberg–Marquardt damping :math:`\lambda`, a scalar.
        error (casadi.SX | None): the error e(q), m×1, or None for a :class:`RateTask`.
    """

    A: ca.SX
    b: ca.SX
    weight: ca.SX
    damping: ca.SX
    error: ca.SX | None

    def normal_terms(self, rhs: ca.SX) -> tuple[ca.SX, ca.SX]:
        r""":math:`A^T W A` and :math:`A^T W r` for a right-hand side :math:`r` (``b``, or the
        error): the pieces of every quadratic the term adds, to a step's QP or to a stage of
        a horizon.

        Args:
            rhs: the right-hand side :math:`r`, m×1.

        Returns:
            tuple[casadi.SX, casadi.SX]: :math:`A^T W A` (n×n) and :math:`A^T W r` (n×1).
        """
        WA = ca.diag(self.weight) @ self.A
        return self.A.T @ WA, WA.T @ rhs


@dataclass(frozen=True)
class TaskEvaluation:
    r""":class:`TaskObjective` evaluated at one configuration, as numpy arrays.

    Attributes:
        A (numpy.ndarray): shape ``(m, n)``.
        b (numpy.ndarray): shape ``(m,)``, m/s or rad/s per row.
        weight (numpy.ndarray): shape ``(m,)``.
        damping (float): the Levenberg–Marquardt damping :math:`\lambda`.
        error (numpy.ndarray): shape ``(m,)`` (m or rad per row); empty for a :class:`RateTask`.
    """

    A: np.ndarray
    b: np.ndarray
    weight: np.ndarray
    damping: float
    error: np.ndarray


class Task(Parametrized, ABC):
    r"""Base class of all tasks; ``priority`` 0 is the highest and is fixed at construction.

    ``weight``, ``gain`` and ``lm_damping`` are live: a value written after a controller
    is built takes effect at its next step.

    Args:
        weight: W, a scalar ≥ 0 or one value per error row (the row count is checked when
            the task is built); it multiplies the squared residual (m/s or rad/s per row).
        gain: :math:`\gamma` in 1/s, or ``None`` for 1/dt (remove the whole error in one step).
        lm_damping: :math:`\mu` ≥ 0, the Levenberg–Marquardt factor: the term adds
            :math:`\lambda\|\dot q\|^2` with :math:`\lambda = \mu\,\ell\,\|W^{1/2} e\|`
            (:data:`LM_LEVER`).
        priority: the priority level, an integer ≥ 0 (0 is the highest).
        name: what an export (:func:`qpik.export`) calls it; default its class name in snake
            case and its index in the controller's list (``frame_task_0``).

    Raises:
        InvalidInputError: a negative or non-finite weight, gain or damping, a priority
            that is not an integer ≥ 0, or a name that is not a C identifier.
    """

    gain = GainParameter()
    lm_damping = ScalarParameter()

    def __init__(
        self,
        weight: Any = 1.0,
        gain: float | None = None,
        lm_damping: float = 0.0,
        priority: int = 0,
        name: str | None = None,
    ) -> None:
        self._init_task(weight, priority, name)
        self.parameter("gain", Task.gain.validated(gain, "gain"))
        self.parameter("lm_damping", Task.lm_damping.validated(lm_damping, "lm_damping"))

    def _init_task(self, weight: Any, priority: int, name: str | None) -> None:
        Parametrized.__init__(self)
        self.name = owner_name(name)
        self._priority = integer(priority, "priority")
        self.parameter("weight", _weights(weight, None))
        # per robot: the evaluate function, and the parameter count it was built for
        self._evaluators: weakref.WeakKeyDictionary[Robot, tuple[int, ca.Function]] = (
            weakref.WeakKeyDictionary()
        )

    # -- parameters -------------------------------------------------------------------------

    @property
    def priority(self) -> int:
        """The priority level (0 is the highest), fixed at construction."""
        return self._priority

    def error_parts(self) -> dict[str, slice]:
        """Named groups of the error's rows reported apart (``StepInfo.error_parts``): a pose
        task's ``position`` (m) and ``orientation`` (rad); default none."""
        return {}

    @property
    def weight(self) -> Any:
        """The weight, a float or an array with one value per error row (live)."""
        w = self._view("weight")
        return float(w[0]) if w.size == 1 else w.copy()

    @weight.setter
    def weight(self, value: Any) -> None:
        self._view("weight")[...] = _weights(value, self._view("weight").size)

    @property
    def ready(self) -> bool:
        """False while a target the task needs has not been set."""
        return True

    # -- the contract -------------------------------------------------------------------------

    @abstractmethod
    def error(self, ctx: BuildContext) -> ca.SX:
        """The symbolic error e(q): target minus current, a column of m values.

        Args:
            ctx: the build context: ``ctx.q`` (n×1 joint symbols), ``ctx.chain`` (the
                symbolic kinematics), ``ctx.params`` (this task's parameters), ``ctx.dt``.

        Returns:
            casadi.SX: m×1, in m (positions) or rad (angles) per row.
        """

    def jacobian(self, ctx: BuildContext, error: ca.SX) -> ca.SX:
        """The task matrix :math:`A = -\\partial e/\\partial q` (m×n); by default CasADi
        differentiates ``error``. Override it with an exact, cheaper expression.

        Args:
            ctx: the build context (see :meth:`error`).
            error: the symbolic error :meth:`error` returned, m×1.

        Returns:
            casadi.SX: m×n.
        """
        return -ca.jacobian(error, ctx.q)

    def feedforward(self, ctx: BuildContext, error: ca.SX) -> ca.SX | float:
        """The feed-forward rate :math:`\\dot x_{ff}` of the error's rows (default 0).

        Args:
            ctx: the build context (see :meth:`error`).
            error: the symbolic error, m×1.

        Returns:
            casadi.SX | float: m×1 (m/s or rad/s per row), or 0.
        """
        return 0.0

    def weights(self, ctx: BuildContext, rows: int) -> ca.SX:
        """The per-row weights W of the QP term (the ``weight`` parameter, broadcast).

        Args:
            ctx: the build context (see :meth:`error`).
            rows: m, the number of error rows.

        Returns:
            casadi.SX: m×1.

        Raises:
            InvalidInputError: the task has several weights, but not m.
        """
        return _broadcast(self, ctx.params["weight"], rows)

    def objective(self, ctx: BuildContext) -> TaskObjective:
        """The QP term of the module docstring, built from :meth:`error`.

        Args:
            ctx: the build context (see :meth:`error`).

        Returns:
            TaskObjective: A, b, W, the damping and the error.

        Raises:
            InvalidInputError: the error is not a column of SX, or does not depend on q.
        """
        e = _column(self, self.error(ctx), "error")
        m, n = e.numel(), ctx.q.numel()
        A = _matrix(self, self.jacobian(ctx, e), m, n)
        if A.is_zero() and type(self).jacobian is Task.jacobian:
            raise InvalidInputError(
                f"{self!r}: its error does not depend on q (build it from ctx.q), "
                "so no joint rate can change it"
            )
        b = self.feedforward(ctx, e) + gain_symbol(ctx.params["gain"], ctx.dt) * e
        W = self.weights(ctx, m)
        damping = ctx.params["lm_damping"] * LM_LEVER * ca.sqrt(ca.dot(W * e, e))
        return TaskObjective(A, _column(self, b, "b", m), W, damping, e)

    def stage_target(self, value: Any) -> tuple[str, np.ndarray]:
        """For a preview (:meth:`qpik.MPC.set_reference`): the name of the parameter that holds
        this task's target, and ``value`` checked as a target and flattened like it.

        Args:
            value: one target, as the task's ``set_target`` takes it.

        Returns:
            tuple[str, numpy.ndarray]: the parameter's name and the flat target.

        Raises:
            InvalidInputError: the task has no target, or ``value`` is not one.
        """
        raise InvalidInputError(f"{self!r} has no target to preview")

    def stage_targets(self, values: Any, count: int) -> tuple[str, np.ndarray]:
        """:meth:`stage_target` for a sequence of ``count`` targets.

        Args:
            values: a sequence of ``count`` targets, one per stage.
            count: the number of stages.

        Returns:
            tuple[str, numpy.ndarray]: the parameter's name and an array of shape
            ``(count, size)``.

        Raises:
            InvalidInputError: not ``count`` targets, or one is not a target.
        """
        if isinstance(values, (str, bytes)) or not hasattr(values, "__len__") or len(values) != count:
            size = len(values) if hasattr(values, "__len__") else "no sequence"
            raise InvalidInputError(
                f"a reference for {self!r} needs {count} targets (one per stage), got {size}"
            )
        checked = [self.stage_target(value) for value in values]
        return checked[0][0], np.array([flat for _, flat in checked])

    # -- debugging ----------------------------------------------------------------------------

    def evaluate(self, robot: Robot, q: Any, dt: float = 0.01, qd_prev: Any = None) -> TaskEvaluation:
        """The task's numeric A, b, weight, damping and error at ``q`` (current parameters),
        to debug a task.

        Args:
            robot: the robot the task is built for.
            q: joint positions, shape ``(n,)`` (rad or m).
            dt: the step, s.
            qd_prev: the previous command, shape ``(n,)`` (rad/s or m/s; default zero).

        Returns:
            TaskEvaluation: the term's arrays.

        Raises:
            InvalidInputError: a wrong shape, a non-finite value or ``dt`` not positive.
        """
        q = joint_vector(q, robot.n)
        qd_prev = np.zeros(robot.n) if qd_prev is None else joint_vector(qd_prev, robot.n, "qd_prev")
        size, function = self._evaluators.get(robot, (-1, None))
        if function is None or size != self._values.size:
            ctx, symbol = BuildContext.for_owner(robot, self)
            term = self.objective(ctx)
            error = term.error if term.error is not None else ca.SX(0, 1)
            function = ca.Function(
                "evaluate",
                [ctx.q, ctx.dt, ctx.qd_prev, symbol],
                [term.A, term.b, term.weight, term.damping, error],
            )
            self._evaluators[robot] = (self._values.size, function)
        A, b, w, damping, e = (
            np.array(v, dtype=float) for v in function(q, positive(dt, "dt"), qd_prev, self._values)
        )
        return TaskEvaluation(A.reshape(-1, robot.n), b.ravel(), w.ravel(), damping.item(), e.ravel())

    def __repr__(self) -> str:
        return f"{type(self).__name__}(priority={self.priority})"


class RateTask(Task):
    r"""A term on the joint rates that is not the error of a configuration:
    :math:`w\,\|A\dot q - b\|^2` with A and b given by :meth:`rates` (no gain, no error,
    no Levenberg–Marquardt damping). The MPC applies it to every stage's rates.

    Args:
        weight: w, a scalar ≥ 0 or one value per row of A.
        priority: the priority level, an integer ≥ 0 (0 is the highest).
        name: what an export (:func:`qpik.export`) calls it; default its class name in snake
            case and its index in the controller's list (``frame_task_0``).
    """

    def __init__(self, weight: Any = 1.0, priority: int = 0, name: str | None = None) -> None:
        self._init_task(weight, priority, name)

    @property  # type: ignore[override]
    def gain(self) -> float | None:
        raise AttributeError(f"{type(self).__name__} is a rate task: it has no error, so no gain")

    @property  # type: ignore[override]
    def lm_damping(self) -> float:
        raise AttributeError(f"{type(self).__name__} is a rate task: it has no lm_damping")

    def error(self, ctx: BuildContext) -> ca.SX:
        raise TypeError(f"{type(self).__name__} is a rate task: it has no error")

    @abstractmethod
    def rates(self, ctx: BuildContext) -> tuple[ca.SX, ca.SX]:
        """The rows and the desired value of :math:`A\\dot q`.

        Args:
            ctx: the build context (see :meth:`Task.error`).

        Returns:
            tuple[casadi.SX, casadi.SX]: ``A`` (m×n) and ``b`` (m×1, rad/s or m/s).
        """

    def objective(self, ctx: BuildContext) -> TaskObjective:
        rates = self.rates(ctx)
        if not (isinstance(rates, tuple) and len(rates) == 2):
            raise InvalidInputError(
                f"{self!r}: rates() must return a pair (A, b), got {type(rates).__name__}"
            )
        A = _symbolic(self, rates[0], "A")
        b = rates[1]
        m, n = A.shape[0], ctx.q.numel()
        return TaskObjective(
            _matrix(self, A, m, n), _column(self, b, "b", m), self.weights(ctx, m), ca.SX(0.0), None
        )


def _weights(value: Any, size: int | None) -> np.ndarray:
    w = finite_array(value, "weight").reshape(-1)
    if w.size == 0 or (size is not None and w.size not in (1, size)):
        raise InvalidInputError(
            f"weight must be a scalar{'' if size is None else f' or {size} values'}"
            f", got shape {np.shape(value)}"
        )
    if np.any(w < 0):
        raise InvalidInputError(f"weight must be >= 0, got {value!r}")
    return np.broadcast_to(w, (size,)) if size is not None else w


def _broadcast(task: Task, weight: ca.SX, rows: int) -> ca.SX:
    if weight.numel() == 1:
        return ca.repmat(weight, rows, 1)
    if weight.numel() != rows:
        raise InvalidInputError(f"{task!r} has {weight.numel()} weights for {rows} error rows")
    return weight


def _symbolic(task: Task, value: Any, what: str) -> ca.SX:
    """``value`` (SX, DM, numbers) as SX, or a named error."""
    if isinstance(value, ca.SX):
        return value
    if isinstance(value, ca.MX):
        raise InvalidInputError(
            f"{task!r}: {what} must be built in SX from ctx.q (an MX expression was given)"
        )
    try:
        return ca.SX(np.asarray(value, dtype=float) if not isinstance(value, ca.DM) else value)
    except (TypeError, ValueError, NotImplementedError, RuntimeError):
        raise InvalidInputError(
            f"{task!r}: {what} must be a CasADi SX expression of ctx.q (or numbers), "
            f"got {type(value).__name__}"
        ) from None


def _column(task: Task, value: Any, what: str, rows: int | None = None) -> ca.SX:
    column = _symbolic(task, value, what)
    if not column.is_column() or (rows is not None and column.numel() != rows):
        raise InvalidInputError(
            f"{task!r}: {what} must be a column of {rows or 'm'} values, got shape {column.shape}"
        )
    return column


def _matrix(task: Task, value: Any, rows: int, cols: int) -> ca.SX:
    matrix = _symbolic(task, value, "A")
    if matrix.shape != (rows, cols):
        raise InvalidInputError(f"{task!r}: A must be {rows}×{cols}, got {matrix.shape}")
    return matrix
