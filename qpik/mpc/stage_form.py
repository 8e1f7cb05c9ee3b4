r"""The horizon's QP in its sparse stage form, solved by PIQP (an interior point method).

The condensed QP (:mod:`qpik.mpc.condensed`) eliminates the states and hands a dense
problem to an active-set method, whose iterations grow with the constraints that change
at once (a target that jumps turns over hundreds of them). Here the states stay:
variables :math:`v = (u_0, q_1, u_1, q_2, \dots, u_{N-1}, q_N)`, and

.. math::
   \min_v\ \sum_{k=0}^{N-1} \tfrac12 u_k^T D_k u_k - r_k^T u_k
          + \sum_{k=1}^{N} \tfrac12 q_k^T Q_k q_k + \bar q_k^T q_k
   \quad\text{s.t.}\quad q_{k+1} = q_k + \Delta t\,u_k\ (q_0\ \text{given}),

with the stage model's terms (:mod:`qpik.mpc.stage`: :math:`Q_k = \beta_k M_k/\Delta
t^2`), in the per-step controller's units as the condensed QP (in the horizon's own,
times :math:`\Delta t^2`, PIQP's tolerance let a UR5e's one-stage horizon stray 1.3e-3
rad/s from DAQP's answer, against 1e-5 here), the inputs' bounds as bounds on
:math:`u_k`, the positions' on :math:`q_k`, and
every other row of the condensed QP on the stage it belongs to: a row of stage k reads
:math:`u_k`, :math:`u_{k-1}` and the sum of the inputs before, :math:`c^T U = D^T u_k +
(\beta + \Delta t\gamma)^T u_{k-1} + \Delta t\,\gamma^T\sum_{i<k-1} u_i`, which is
:math:`\gamma^T q_k + \beta^T u_{k-1} + D^T u_k - \gamma^T q_0` (the rate changes, the
stopping room, a bound piece, a collision row of a predicted stage, a first-stage row).
Only the rows in use (a finite bound) go to PIQP, set up afresh each solve; with the
variables in stage order its KKT system is block-banded, which PIQP's multistage solver
factors stage by stage.

An interior point method takes a number of iterations that hardly depends on how many
constraints are active (``benchmarks/mpc.py --stage-form``), each one factorisation of
the banded KKT system; it cannot be stopped on a clock, so the time budget
(:mod:`qpik.mpc.budget`) gives it the iterations that fit, and a solve stopped there has
no solution (the step falls back, :mod:`qpik.mpc.fallback`). Its answer holds the
constraints to PIQP's tolerance (1e-9 here); the MPC's repair then puts every input
exactly inside its stage's bounds.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

from qpik.exceptions import InfeasibleError, InvalidInputError, SolverError
from qpik.mpc.condensed import CondensedQP
from qpik.mpc.horizon_rows import HorizonRows
from qpik.mpc.stage import StageModel
from qpik.solvers.base import LimitReachedError

FORMS = ("condensed", "stage")
"""The forms of the horizon's constrained QP: condensed onto the inputs (a qpik backend,
default DAQP) or the sparse stage form (PIQP)."""

_TOLERANCE = 1e-9  # PIQP's absolute tolerance (the per-step controller's units)
_STAGED = 1e-12  # how far a row's coefficients on the earlier inputs may differ from dt·γ
_MAX_ITERATIONS = 250  # PIQP's default: without a time budget


def _piqp() -> ModuleType:
    try:
        import piqp  # type: ignore[import-untyped]  # optional: qp_form="stage" needs it
    except ImportError:
        raise InvalidInputError("qp_form='stage' needs the piqp package (pip install piqp)") from None
    return piqp


def _sparse() -> Any:
    import scipy.sparse  # type: ignore[import-untyped]  # loaded with the stage form alone

    return scipy.sparse


class StageFormQP:
    """The stage form (module docstring) of ``condensed`` with the rows ``rows`` writes,
    its costs from ``stage`` evaluated along the plan. :meth:`solve` reads them as they are
    (softened, relaxed) and returns the inputs U (N·n,). ``status``, ``iterations`` and
    ``solve_time`` (PIQP's iterations, s) describe the last solve, as a backend's do."""

    name = "piqp"

    def __init__(self, condensed: CondensedQP, rows: HorizonRows, stage: StageModel) -> None:
        self.piqp, self.sparse = _piqp(), _sparse()
        self.condensed, self.stage = condensed, stage
        n, N, dt = condensed.n, condensed.N, condensed.dt
        self.n, self.N, self.dt = n, N, dt
        self.size = 2 * N * n
        self.status, self.iterations, self.solve_time = "not run", 0, 0.0
        self._iterations: int | None = None
        self._own = slice(condensed.position_rows.stop, condensed.qp.l.size)  # rows on stages
        self._stage_of = self._row_stages(rows)
        self._layout()
        p = condensed.limits
        self._joints = np.flatnonzero(np.isfinite(p.lo) | np.isfinite(p.hi))
        self._position_at = ((2 * np.arange(2, N + 1) - 1)[:, None] * n + self._joints).reshape(-1)  # q_2..
        self._inputs_at = (2 * np.arange(N)[:, None] * n + np.arange(n)).reshape(-1)
        self._b = np.zeros(N * n)
        self._lower, self._upper = np.full(self.size, -np.inf), np.full(self.size, np.inf)

    def _row_stages(self, rows: HorizonRows) -> np.ndarray:
        """The stage of each row after the positions: the condensed QP's own by their last
        input (constant rows), the first stage's rows 0, a predicted stage's share its stage."""
        condensed, N, n = self.condensed, self.N, self.n
        own = condensed.qp.C[self._own.start : condensed.extra.start].reshape(-1, N, n)
        last = N - 1 - np.argmax(np.any(own != 0.0, axis=2)[:, ::-1], axis=1)
        shares = np.arange(rows.capacity - rows.first) // rows.per_stage + 1
        return np.r_[last, np.zeros(rows.first, dtype=int), shares]

    def _layout(self) -> None:
        """Where P's upper blocks lie, the dynamics (a constant matrix) and the columns of
        each row's entries: u_k, and from stage 1 on u_{k-1} and q_k. The variables run
        stage by stage, (u_0, q_1, u_1, q_2, ...), so that the KKT system is banded."""
        sparse, n, N, dt = self.sparse, self.n, self.N, self.dt
        a, b = np.triu_indices(n)
        at = np.arange(2 * N)[:, None] * n
        self._triu, self._P_at = (a, b), ((at + a).reshape(-1), (at + b).reshape(-1))
        # the dynamics, row k n + j: q_{k+1} - q_k - dt u_k = 0 (q_0 on the right)
        k, j = np.divmod(np.arange(N * n), n)
        rows = np.r_[k * n + j, k * n + j, (k * n + j)[k >= 1]]
        columns = np.r_[2 * k * n + j, (2 * k + 1) * n + j, ((2 * k - 1) * n + j)[k >= 1]]
        values = np.r_[np.full(N * n, -dt), np.ones(N * n), -np.ones(int(np.sum(k >= 1)))]
        self._A = sparse.csc_matrix((values, (rows, columns)), shape=(N * n, self.size))
        k = self._stage_of
        blocks = [2 * k * n, 2 * np.maximum(k - 1, 0) * n, (2 * k - 1) * n]  # u_k, u_{k-1}, q_k
        self._columns = np.concatenate([b[:, None] + np.arange(n) for b in blocks], axis=1)  # (rows, 3n)
        self._entries = np.repeat(np.stack([k >= 0, k >= 1, k >= 1], axis=1), n, axis=1)

    @classmethod
    def of(
        cls, form: str, condensed: CondensedQP, rows: HorizonRows, stage: StageModel
    ) -> StageFormQP | None:
        """The stage form for ``form`` "stage", None for "condensed"."""
        if form not in FORMS:
            raise InvalidInputError(f"qp_form must be one of {FORMS}, got {form!r}")
        return cls(condensed, rows, stage) if form == "stage" else None

    def limit(self, iterations: int | None = None, seconds: float | None = None) -> bool:
        """Stop the next solves after ``iterations`` (PIQP has no clock: ``seconds`` is not
        read); always True."""
        self._iterations = iterations
        return True

    def reset(self) -> None:
        """Nothing to forget: an interior point method starts every solve afresh."""

    def _rows(self, q0: np.ndarray) -> tuple[Any, np.ndarray, np.ndarray]:
        """The rows in use (a finite bound) on the stage variables (module docstring), as a
        CSC matrix, and their bounds."""
        N, n, dt, qp = self.N, self.n, self.dt, self.condensed.qp
        low, high = qp.l[self._own], qp.u[self._own]
        used = np.isfinite(low) | np.isfinite(high)
        C, k = qp.C[self._own][used].reshape(-1, N, n), self._stage_of[used]
        r = np.arange(k.size)
        gamma = np.where((k >= 2)[:, None], C[:, 0] / dt, 0.0)
        earlier = (np.arange(N)[None, :] < (k - 1)[:, None])[:, :, None]  # u_0..u_{k-2}
        later = (np.arange(N)[None, :] > k[:, None])[:, :, None]
        if np.any(np.abs(C - dt * gamma[:, None, :]) * earlier > _STAGED) or np.any(C * later):
            raise SolverError("a row of the horizon does not have a stage's form")
        values = np.concatenate([C[r, k], C[r, np.maximum(k - 1, 0)] - dt * gamma, gamma], axis=1)
        entries = self._entries[used]
        rows = np.broadcast_to(r[:, None], entries.shape)[entries]
        G = self.sparse.csc_matrix(
            (values[entries], (rows, self._columns[used][entries])), shape=(k.size, self.size)
        )
        offset = gamma @ q0
        return G, low[used] + offset, high[used] + offset

    def solve(self) -> np.ndarray:
        """The inputs U (N·n,) of the QP as the condensed QP and the stage model hold it now.

        Raises:
            InfeasibleError: PIQP finds the rows infeasible.
            LimitReachedError: it stopped at its iteration limit (the time budget's, or its
                own without a budget).
            SolverError: a row is not of a stage's form.
        """
        N, n, qp, stage = self.N, self.n, self.condensed.qp, self.stage
        q0 = stage.q[0]
        a, b = self._triu
        costs = np.stack([stage.D[:N], stage.Qx[1 : N + 1]], axis=1)[:, :, a, b].reshape(-1)
        P = self.sparse.csc_matrix((costs, self._P_at), shape=(self.size, self.size))
        c = np.stack([-stage.r[:N], stage.qx[1 : N + 1]], axis=1).reshape(-1)
        self._b[:n] = q0
        self._lower[self._inputs_at], self._upper[self._inputs_at] = qp.lb, qp.ub
        positions = self.condensed.position_rows
        here = np.tile(q0[self._joints], N - 1)
        self._lower[self._position_at] = qp.l[positions] + here
        self._upper[self._position_at] = qp.u[positions] + here
        G, low, high = self._rows(q0)
        # a fresh setup each solve, with the rows in use alone: measured faster than
        # updating one of fixed pattern whose unused rows stay (hostile run, CPU median
        # 5.0 against 6.3 ms, 6.3 against 7.7 ms in two alternated runs of 300 steps);
        # PIQP's multistage KKT solver, on the variables in stage order, against its
        # general sparse LDL^T: CPU median 3.27 against 4.42 ms, p99 4.43 against 7.12
        # (and 3.50 against 4.75, 5.24 against 6.85 in a second run), the same iterations
        solver = self.piqp.SparseSolver()
        settings = solver.settings
        settings.verbose, settings.compute_timings = False, True
        settings.eps_abs, settings.eps_rel = _TOLERANCE, 0.0
        settings.max_iter = self._iterations or _MAX_ITERATIONS
        settings.kkt_solver = self.piqp.KKTSolver.sparse_multistage
        solver.setup(P, c, self._A, self._b, G, low, high, self._lower, self._upper)
        return self._result(solver, solver.solve())

    def _result(self, solver: Any, status: Any) -> np.ndarray:
        piqp, info = self.piqp, solver.result.info
        self.iterations, self.solve_time = int(info.iter), float(info.solve_time)
        self.status = "optimal" if status == piqp.PIQP_SOLVED else str(status).rsplit(".", 1)[-1]
        if status in (piqp.PIQP_PRIMAL_INFEASIBLE, piqp.PIQP_DUAL_INFEASIBLE):
            raise InfeasibleError(f"piqp: {self.status}")
        if status == piqp.PIQP_MAX_ITER_REACHED:
            raise LimitReachedError(f"piqp: {self.status}")
        if status != piqp.PIQP_SOLVED:
            raise SolverError(f"piqp: {self.status}")
        return np.array(solver.result.x[self._inputs_at])
