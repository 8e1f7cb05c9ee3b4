r"""Move away from singularities along the gradient of the Yoshikawa index."""

from __future__ import annotations

import casadi as ca

from qpik._checks import positive
from qpik.context import BuildContext
from qpik.parameters import ScalarParameter
from qpik.tasks.base import RateTask


def yoshikawa_symbolic(J: ca.SX) -> ca.SX:
    r"""The product of the singular values of J, :math:`|\prod_i R_{ii}|` for the QR
    factorisation of :math:`J^T` (or of J when it is tall); it equals
    :math:`\sqrt{\det(J J^T)}` when m ≤ n, and CasADi differentiates it without a
    symbolic determinant.

    Args:
        J: a symbolic m×n Jacobian.

    Returns:
        casadi.SX: the scalar index.
    """
    _, R = ca.qr(J.T if J.size1() <= J.size2() else J)
    diagonal = ca.diag(R)
    product = diagonal[0]
    for i in range(1, diagonal.numel()):
        product = product * diagonal[i]
    return ca.fabs(product)


class ManipulabilityTask(RateTask):
    r"""Raise the manipulability :math:`m(q) = \sqrt{\det(J J^T)}` of ``frame``:

    .. math:: w\,\|\dot q - k\,\nabla_q m(q)\|^2

    (a rate task: :math:`A = I`, :math:`b = k\nabla m`, gain :math:`k` in 1/s per unit of m).
    At a lower priority than tracking it chooses the self-motion :math:`\dot q_1` that
    improves manipulability, as the notes suggest (§4.3). It has no error.

    Args:
        frame: the frame whose Jacobian is measured (default the robot's tip); fixed after
            the build.
        weight: w ≥ 0 (rates in rad/s or m/s).
        gain: k > 0, in 1/s per unit of m (live).
        priority: the priority level, an integer ≥ 0 (0 is the highest).
    """

    fixed_after_build = ("frame",)

    gain = ScalarParameter(positive)  # type: ignore[assignment]

    def __init__(
        self,
        frame: str | None = None,
        weight: float = 1e-2,
        gain: float = 1.0,
        priority: int = 0,
        name: str | None = None,
    ) -> None:
        super().__init__(weight, priority, name)
        self.frame = frame
        self.parameter("gain", 0.0)
        self.gain = gain

    @staticmethod
    def gradient(ctx: BuildContext, frame: str) -> ca.SX:
        """Symbolic :math:`\\nabla_q m(q)` of the frame's full 6×n Jacobian.

        Args:
            ctx: the build context (see :meth:`Task.error`).
            frame: the frame's name.

        Returns:
            casadi.SX: n×1.
        """
        return ca.gradient(yoshikawa_symbolic(ctx.chain.jacobian(frame)), ctx.q)

    def rates(self, ctx: BuildContext) -> tuple[ca.SX, ca.SX]:
        frame = ctx.robot.tip if self.frame is None else self.frame
        return ca.SX.eye(ctx.q.numel()), ctx.params["gain"] * self.gradient(ctx, frame)

    def __repr__(self) -> str:
        frame = "tip" if self.frame is None else repr(self.frame)
        return f"ManipulabilityTask({frame}, weight={self.weight:g}, priority={self.priority})"
