r"""The notes' drift-correcting term of the constrained RMRC QP (§4.4.3)."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from qpik._checks import finite_array
from qpik.context import BuildContext
from qpik.exceptions import InvalidInputError
from qpik.tasks.base import Task


class DriftCorrectionTask(Task):
    r"""Keep the integrated joints on a reference trajectory :math:`q_d(t)`:

    .. math:: \gamma\,\| q_d - (q + \Delta t\,\dot q) \|^2

    with :math:`\gamma` = ``weight`` in (m/s)²/rad² relative to Cartesian rows
    (:math:`\gamma\Delta t^2 \approx 1` puts both on an equal footing). As a task: error
    :math:`e = q_d - q`, :math:`A = I`, gain fixed at :math:`1/\Delta t` and per-step weight
    :math:`\gamma\Delta t^2`, which is the same term; the MPC uses the same error and
    weight at every stage, which keeps its balance with the Cartesian tasks.

    Added to a feed-forward tracking task (:math:`\|\dot x - J\dot q\|^2`), it removes the
    drift that Euler integration of resolved rates accumulates. Call
    :meth:`set_reference` every step with the reference for the end of the step.

    Args:
        weight: :math:`\gamma` ≥ 0, in (m/s)²/rad² relative to Cartesian rows.
        priority: the priority level, an integer ≥ 0 (0 is the highest).
    """

    def __init__(self, weight: float, priority: int = 0, name: str | None = None) -> None:
        super().__init__(weight, None, 0.0, priority, name)
        self._reference_size: int | None = None

    @property  # type: ignore[override]
    def gain(self) -> None:
        """Always ``None`` (1/dt), so that the term is the error after the step."""
        return None

    @property
    def ready(self) -> bool:
        return self._reference_size is not None

    def set_reference(self, q_d: Any) -> None:
        """Set the reference joint vector :math:`q_d` for the end of the coming step.

        Args:
            q_d: shape ``(n,)`` (rad or m); its length is fixed by the first call.

        Raises:
            InvalidInputError: not a 1-D vector, a different length, or a non-finite value.
        """
        q_d = finite_array(q_d, "q_d")
        if q_d.ndim != 1:
            raise InvalidInputError(f"q_d must be a 1-D joint vector, got shape {q_d.shape}")
        if self._reference_size is None:
            self.parameter("reference", q_d)
            self._reference_size = q_d.size
        else:
            self._view("reference")[...] = self.stage_target(q_d)[1]

    def stage_target(self, value: Any) -> tuple[str, np.ndarray]:
        """``("reference", the joint vector)``, once :meth:`set_reference` has fixed its size.

        Args:
            value: shape ``(n,)`` (rad or m).

        Returns:
            tuple[str, numpy.ndarray]: ``"reference"`` and shape ``(n,)``.

        Raises:
            InvalidInputError: :meth:`set_reference` was never called, or a wrong shape.
        """
        if self._reference_size is None:
            raise InvalidInputError(f"{self!r} needs set_reference(q_d) once before a preview")
        return "reference", finite_array(value, "q_d", (self._reference_size,))

    def error(self, ctx: BuildContext) -> ca.SX:
        n = ctx.q.numel()
        if self._reference_size != n:
            raise InvalidInputError(
                f"DriftCorrectionTask needs set_reference(q_d) with {n} joints before the controller is built"
            )
        return ctx.params["reference"] - ctx.q

    def jacobian(self, ctx: BuildContext, error: ca.SX) -> ca.SX:
        return ca.SX.eye(ctx.q.numel())

    def weights(self, ctx: BuildContext, rows: int) -> ca.SX:
        return super().weights(ctx, rows) * ctx.dt**2

    def __repr__(self) -> str:
        return f"DriftCorrectionTask(weight={self.weight:g}, priority={self.priority})"
