r"""Joint-space posture: pull every joint towards a reference configuration."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from qpik._checks import finite_array
from qpik.context import BuildContext
from qpik.exceptions import InvalidInputError
from qpik.tasks.base import Task


class PostureTask(Task):
    r"""Pull the joints towards :math:`q_t`: error :math:`e = q_t - q`, :math:`A = I`,
    term :math:`w\,\|\dot q - \gamma (q_t - q)\|^2`.

    At a lower priority than a tracking task it acts only in that task's null space:
    the notes' self-motion (§3.0.1), used to shape the elbow of a redundant arm.

    Args:
        q_target: the reference configuration :math:`q_t`, shape ``(n,)`` (rad or m).
        weight: w ≥ 0, a scalar or shape ``(n,)`` (residual in rad/s or m/s).
        priority: the priority level, an integer ≥ 0 (0 is the highest).
        gain: :math:`\gamma` in 1/s, or ``None`` for 1/dt.
        lm_damping: :math:`\mu` ≥ 0 (see :class:`Task`).

    Raises:
        InvalidInputError: ``q_target`` is not a non-empty 1-D vector, or ``weight`` has
            neither 1 nor n values.
    """

    def __init__(
        self,
        q_target: Any,
        weight: Any = 1e-3,
        priority: int = 0,
        gain: float | None = None,
        lm_damping: float = 0.0,
        name: str | None = None,
    ) -> None:
        target = finite_array(q_target, "q_target")
        if target.ndim != 1 or target.size == 0:
            raise InvalidInputError(f"q_target must be a 1-D joint vector, got shape {target.shape}")
        self.n = target.size
        w = finite_array(weight, "weight")
        super().__init__(
            np.broadcast_to(w, (self.n,)) if w.ndim == 0 else w, gain, lm_damping, priority, name
        )
        if self._view("weight").size != self.n:
            raise InvalidInputError(f"weight must be a scalar or have {self.n} values, got shape {w.shape}")
        self.parameter("target", target)

    @property
    def target(self) -> np.ndarray:
        """The reference configuration, shape ``(n,)``."""
        return self._view("target").copy()

    def set_target(self, q_target: Any) -> None:
        """Set the reference configuration; it reaches every controller using this task.

        Args:
            q_target: shape ``(n,)`` (rad or m).

        Raises:
            InvalidInputError: a wrong shape or a non-finite value.
        """
        self._view("target")[...] = self.stage_target(q_target)[1]

    def stage_target(self, value: Any) -> tuple[str, np.ndarray]:
        """``("target", the joint vector)`` for a reference configuration of n joints.

        Args:
            value: shape ``(n,)`` (rad or m).

        Returns:
            tuple[str, numpy.ndarray]: ``"target"`` and shape ``(n,)``.
        """
        return "target", finite_array(value, "q_target", (self.n,))

    def error(self, ctx: BuildContext) -> ca.SX:
        if ctx.q.numel() != self.n:
            raise InvalidInputError(f"{type(self).__name__} has {self.n} joints, the robot {ctx.q.numel()}")
        return ctx.params["target"] - ctx.q

    def jacobian(self, ctx: BuildContext, error: ca.SX) -> ca.SX:
        return ca.SX.eye(self.n)

    def __repr__(self) -> str:
        w = self._view("weight")
        weight = f"{w[0]:g}" if np.all(w == w[0]) else np.array2string(w, precision=3)
        return f"{type(self).__name__}(weight={weight}, gain={self.gain}, priority={self.priority})"
