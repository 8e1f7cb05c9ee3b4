r"""What an MPC step executes when its dense QP does not finish within the time budget.

A QP stopped early has no solution to execute (:mod:`qpik.mpc.budget`). The step then
executes, and ``last.fallback`` names, one of :data:`FALLBACKS`:

- the last sqp iterate (sqp, after at least one QP): a solved QP's plan, repaired;
- the per-step command: the per-step controller's QP (:class:`PerStepQP`), solved to its
  optimum (n variables: microseconds). Its box is the first input's exact box, braking
  room included, and its rows the first stage's, so it keeps every limit as the per-step
  controller does.

The plan the step keeps, along which the next step's QP is linearised, is the last plan
shifted by one stage with the command as its first input, repaired into every stage's
bounds. Executing the shifted plan's own first input instead (feasible by construction
for the bounds, though not for a collision row at the current state) was measured and
left: on issue 20's hostile run (``benchmarks/mpc.py``) it kept the plan that a new
target had made wrong, the next QPs ran out of time in turn (461 of 1000 steps against
179) and the tool's error grew by a third, where the per-step command moves the
linearisation towards the target and the next QP converges.
"""

from __future__ import annotations

import numpy as np

from qpik.mpc.stage import StageModel
from qpik.solvers.base import QP, QPSolver

FALLBACKS = ("the last sqp iterate", "the per-step command")


class PerStepQP:
    r"""The per-step controller's QP inside a horizon: the first input alone,

    .. math::
       \min_{u}\ \tfrac12 u^T (\beta_1 M_1 + R_0 + (\varepsilon + \lambda_0) I) u
       - u^T\big(\beta_1 (v_1 + M_1(\bar x_1 - q_0))/\Delta t + r_0\big)

    (the condensed QP of one stage, :mod:`qpik.mpc.condensed`, along the plan's first
    state :math:`\bar x_1`) within the first input's box and ``rows`` rows of the first
    stage, solved by ``solver`` (a workspace of its own)."""

    def __init__(self, n: int, rows: int, solver: QPSolver) -> None:
        self.solver = solver
        self.qp = QP(
            H=np.zeros((n, n)),
            g=np.zeros(n),
            lb=np.zeros(n),
            ub=np.zeros(n),
            C=np.zeros((rows, n)),
            l=np.zeros(rows),
            u=np.zeros(rows),
            A=np.zeros((0, n)),
            b=np.zeros(0),
        )
        self._identity = np.eye(n)

    def write(
        self,
        q0: np.ndarray,
        first: tuple[np.ndarray, np.ndarray],
        states: np.ndarray,
        stage: StageModel,
        beta: float,
        dt: float,
    ) -> None:
        """The cost along the plan's states (N+1, n) from ``stage`` evaluated along them,
        and the box ``first`` (lb, ub)."""
        qp = self.qp
        M = beta * stage.M[1]
        np.add(M, stage.R[0], out=qp.H)
        qp.H += stage.damping[0] * self._identity
        qp.g[...] = -(beta * stage.v[1] + M @ (states[1] - q0)) / dt - stage.r[0]
        qp.lb[...], qp.ub[...] = first

    def solve(self, C: np.ndarray, l: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The command within the box and the rows l ≤ C u ≤ u (rows, n); raises as
        :meth:`QPSolver.solve <qpik.solvers.base.QPSolver.solve>` does."""
        qp = self.qp
        qp.C[...], qp.l[...], qp.u[...] = C, l, u
        return self.solver.solve(qp)
