r"""Minimum-norm joint rates."""

from __future__ import annotations

import casadi as ca

from qpik.context import BuildContext
from qpik.tasks.base import RateTask


class DampingTask(RateTask):
    r"""Penalise joint rates: :math:`w\,\|\dot q\|^2` (a rate task: :math:`A = I`, :math:`b = 0`).

    Among the rates that achieve the other tasks equally well it picks the smallest,
    the Moore–Penrose choice of the notes (§4.3). It has no error and no gain; the MPC
    applies it to every stage's rates.

    Args:
        weight: w ≥ 0 (a scalar or one per joint; rates in rad/s or m/s).
        priority: the priority level, an integer ≥ 0 (0 is the highest).
    """

    def __init__(self, weight: float = 1e-3, priority: int = 0, name: str | None = None) -> None:
        super().__init__(weight, priority, name)

    def rates(self, ctx: BuildContext) -> tuple[ca.SX, ca.SX]:
        n = ctx.q.numel()
        return ca.SX.eye(n), ca.SX.zeros(n)

    def __repr__(self) -> str:
        return f"DampingTask(weight={self.weight:g}, priority={self.priority})"
