r"""The horizon's Gauss–Newton QP, condensed onto the inputs.

States are eliminated exactly (the kinematics are linear in the inputs):
:math:`x_k = q_0 + \Delta t \sum_{i<k} u_i`. Around a plan :math:`\bar x_k` the stage
terms of :mod:`qpik.mpc.stage` give, in the per-step controller's units (the horizon's
cost divided by :math:`\Delta t^2`, so that one stage is the per-step QP),

.. math::
   \min_U\ \tfrac12 U^T H U + g^T U,\qquad
   H_{ij} = T_{\max(i,j)} + \delta_{ij}\,(R_i + (\varepsilon + \lambda_i) I),\qquad
   g_i = -\frac{1}{\Delta t}\sum_{k>i}\beta_k\big(v_k + M_k(\bar x_k - q_0)\big) - r_i

with :math:`T_i = \sum_{k>i}\beta_k M_k` (running sums of the stages' Gauss–Newton
blocks, :math:`\beta_k = 1` except the terminal weight at k = N). The constraint
matrix is constant:

- the first input: the bounds of every constraint at the current state after the last
  command (:meth:`~qpik.mpc.terms.StageTerms.box`: the per-step controller's box,
  braking room included);
- positions, every predicted state k = 2..N: :math:`\min(q_{lo}, q_0) \le q_0 + \Delta
  t\sum_{i<k} u_i \le \max(q_{hi}, q_0)` (a start past a limit may stay or come back, as
  with the per-step controller; the first state is the first input's box);
- rates: bounds :math:`|u_i| \le v`;
- rate changes: :math:`|u_i - u_{i-1}| \le a\Delta t` for i ≥ 1;
- stopping room at the end of the horizon, for joints with rate, acceleration and
  position limits: :math:`q_{lo} \le x_N + (v/a)\,u_{N-1} \le q_{hi}`. A joint at rate
  :math:`u` needs at most :math:`u^2/2a \le u\,v/a` to stop, so every plan ends where
  the arm can still brake within its limits, and the last plan shifted by one stage
  (ending in one braking step) satisfies the next QP: the horizon stays feasible.

The joint structure (q_lo, q_hi, v, a) is what the constraints' bounds say in those forms
(:mod:`qpik.mpc.terms`); rows of other kinds come after these (``extra_rows``).
"""

from __future__ import annotations

import numpy as np

from qpik.mpc.stage import StageModel
from qpik.mpc.terms import JointStructure
from qpik.solvers.base import QP

_IMPLIED = 1e-12  # rad: how far inside its bounds a position row's reach must stay to be left out


class CondensedQP:
    """The QP of the module docstring for a horizon of ``N`` stages; :meth:`update` writes
    it in place for the current state, the first input's box and the plan, :meth:`relax`
    drops the predicted rate-change and stopping rows (see :class:`~qpik.MPC`).
    ``extra_rows`` more rows at the end are left to others (:class:`~qpik.MPC`)."""

    def __init__(
        self, n: int, N: int, dt: float, limits: JointStructure, terminal_weight: float, extra_rows: int = 0
    ) -> None:
        self.n, self.N, self.dt, self.limits = n, N, dt, limits
        size = N * n
        self.beta = np.ones(N)
        self.beta[-1] = terminal_weight
        self._gather, self._diagonal = _hessian_indices(n, N)
        self._sums = np.empty((N, n, n))
        positioned = np.flatnonzero(np.isfinite(limits.lo) | np.isfinite(limits.hi))
        braked = np.flatnonzero(np.isfinite(limits.a))
        stopping = np.intersect1d(np.intersect1d(positioned, braked), np.flatnonzero(np.isfinite(limits.v)))
        self._positioned, self._stopping, self._braked = positioned, stopping, braked
        C, self._positions, self._changes = self._joint_rows()
        self._fixed = C.shape[0]
        C = np.vstack([C, np.zeros((extra_rows, size))])  # rows written by others, after these
        self.qp = QP(
            H=np.zeros((size, size)),
            g=np.zeros(size),
            lb=np.tile(-limits.v, N),
            ub=np.tile(limits.v, N),
            C=C,
            l=np.zeros(C.shape[0]),
            u=np.zeros(C.shape[0]),
            A=np.zeros((0, size)),
            b=np.zeros(0),
        )
        self.qp.l[self._fixed :], self.qp.u[self._fixed :] = -np.inf, np.inf
        self._change_step = np.tile(limits.a[braked] * dt, N - 1)

    def _joint_rows(self) -> tuple[np.ndarray, int, int]:
        """The joint structure's rows on U (module docstring), in this order: positions
        after k = 2..N inputs, rate changes between inputs k-1 and k, stopping room; and
        where the rate changes and the stopping rows begin."""
        N, n, dt, limits = self.N, self.n, self.dt, self.limits
        rows: list[np.ndarray] = []
        for k in range(2, N + 1):  # (the state after one input: the first input's box)
            for j in self._positioned:
                row = np.zeros(N * n)
                row[j : k * n : n] = dt
                rows.append(row)
        positions = len(rows)
        for k in range(1, N):
            for j in self._braked:
                row = np.zeros(N * n)
                row[k * n + j], row[(k - 1) * n + j] = 1.0, -1.0
                rows.append(row)
        changes = len(rows)
        for j in self._stopping:
            row = np.zeros(N * n)
            row[j::n] = dt
            row[(N - 1) * n + j] += limits.v[j] / limits.a[j]
            rows.append(row)
        return (np.array(rows) if rows else np.zeros((0, N * n))), positions, changes

    def update(
        self, q0: np.ndarray, first: tuple[np.ndarray, np.ndarray], plan: np.ndarray, stage: StageModel
    ) -> None:
        """Write H, g and the state-dependent bounds for the state ``q0``, the first input's
        box (lb, ub) and the linearisation plan (N+1, n), from ``stage`` evaluated along it."""
        N, n, dt, lim, qp = self.N, self.n, self.dt, self.limits, self.qp
        beta = self.beta
        M = stage.M[1:]
        T = self._sums
        np.multiply(beta[:, None, None], M, out=T)
        np.cumsum(T[::-1], axis=0, out=T[::-1])
        H = qp.H.reshape(-1)
        np.take(T.reshape(-1), self._gather, out=H)
        inputs = stage.R[:N] + stage.damping[:N, None, None] * np.eye(n)
        H[self._diagonal] += inputs.reshape(-1)
        offset = plan[1:] - q0
        Md = np.einsum("kij,kj->ki", M, offset)
        w = beta[:, None] * (stage.v[1:] + Md)
        qp.g.reshape(N, n)[...] = -np.cumsum(w[::-1], axis=0)[::-1] / dt - stage.r[:N]
        qp.lb[:n], qp.ub[:n] = first
        p = self._positioned
        low = np.minimum(lim.lo[p] - q0[p], 0.0)
        high = np.maximum(lim.hi[p] - q0[p], 0.0)
        if p.size and N > 1:
            qp.l[: self._positions].reshape(N - 1, p.size)[...] = low
            qp.u[: self._positions].reshape(N - 1, p.size)[...] = high
        change = slice(self._positions, self._changes)
        qp.l[change], qp.u[change] = -self._change_step, self._change_step
        s = self._stopping
        stop = slice(self._changes, self._fixed)
        qp.l[stop] = np.minimum(lim.lo[s] - q0[s], 0.0)
        qp.u[stop] = np.maximum(lim.hi[s] - q0[s], 0.0)

    def times(self, T: np.ndarray, out: np.ndarray) -> None:
        """``out`` = C T for the QP's own rows C (the positions, rate changes and stopping
        rows, not those left to others) and a matrix T (N·n, k), from their structure: the
        positions' rows are running sums over the stages of T's rows, the rate changes'
        differences, the stopping rows sums."""
        N, n, dt, lim = self.N, self.n, self.dt, self.limits
        width = T.shape[1]
        R = T.reshape(N, n, width)
        p, s, braked = self._positioned, self._stopping, self._braked
        if p.size and N > 1:  # the state after k inputs, k = 2..N: Σ_{i<k} dt·T_i
            positions = out[: self._positions].reshape(N - 1, p.size, width)
            np.multiply(np.cumsum(R[:, p], axis=0)[1:], dt, out=positions)
        change = out[self._positions : self._changes].reshape(N - 1, braked.size, width)
        np.subtract(R[1:, braked], R[:-1, braked], out=change)
        stop = out[self._changes : self._fixed]
        np.multiply(R[:, s].sum(axis=0), dt, out=stop)
        stop += (lim.v[s] / lim.a[s])[:, None] * R[N - 1, s]

    def needed_positions(self) -> np.ndarray:
        r"""Which position rows (a mask) some U within the other constraints could break:
        the input :math:`u_k` of a joint lies within its bounds and, with rate-change
        rows, within :math:`[lo_{k-1} - a\Delta t, hi_{k-1} + a\Delta t]` of the last
        input's reach, so the state after k inputs within :math:`q_0 + \Delta t\sum_{i<k}
        [lo_i, hi_i]`; a row whose bounds hold all of that is implied."""
        qp, N, n, dt, p = self.qp, self.N, self.n, self.dt, self._positioned
        if not p.size or N < 2:
            return np.zeros(0, dtype=bool)
        low, high = qp.lb.reshape(N, n)[:, p].copy(), qp.ub.reshape(N, n)[:, p].copy()
        step = np.full(n, np.inf)  # per joint, the rate change its rows allow (inf: none)
        if self._braked.size:
            changes = slice(self._positions, self._changes)
            bounds = np.maximum(qp.u[changes], -qp.l[changes]).reshape(N - 1, self._braked.size)
            step[self._braked] = np.max(bounds, axis=0)
        step = step[p]
        for k in range(1, N):
            np.minimum(high[k], high[k - 1] + step, out=high[k])
            np.maximum(low[k], low[k - 1] - step, out=low[k])
        reach_high, reach_low = np.cumsum(high, axis=0)[1:] * dt, np.cumsum(low, axis=0)[1:] * dt
        rows = slice(0, self._positions)
        lower, upper = qp.l[rows].reshape(N - 1, p.size), qp.u[rows].reshape(N - 1, p.size)
        implied = (reach_high <= upper - _IMPLIED) & (reach_low >= lower + _IMPLIED)
        return ~implied.reshape(-1)

    def relax(self) -> None:
        """Drop the predicted rate-change rows and the stopping rows (the first input's box,
        positions and rates stay: any first input in its box, then rest, satisfies them)."""
        dropped = slice(self._positions, self._fixed)
        self.qp.l[dropped], self.qp.u[dropped] = -np.inf, np.inf

    @property
    def position_rows(self) -> slice:
        """The rows of the predicted positions (stages 2..N, the positioned joints)."""
        return slice(0, self._positions)

    @property
    def extra(self) -> slice:
        """The rows left to others (see ``extra_rows``)."""
        return slice(self._fixed, self.qp.l.size)

    def model_cost(self, q0: np.ndarray, plan: np.ndarray, inputs: np.ndarray, stage: StageModel) -> float:
        r"""The Gauss–Newton model's cost of ``inputs`` (N, n) linearised along ``plan``, in the
        horizon's own units: :math:`\sum_k \beta_k(c_k - v_k^T\delta_k + \tfrac12\delta_k^T M_k
        \delta_k) + \Delta t^2 \sum_k (\tfrac12 u_k^T D_k u_k - r_k^T u_k)`, with
        :math:`\delta_k` the states' distance from the plan."""
        N, dt = self.N, self.dt
        delta = q0 + dt * np.cumsum(inputs, axis=0) - plan[1:]
        Md = np.matmul(stage.M[1:], delta[:, :, None])[:, :, 0]
        state = stage.cost[1:] + np.sum(delta * (0.5 * Md - stage.v[1:]), axis=1)
        Ru = np.matmul(stage.R[:N], inputs[:, :, None])[:, :, 0] + stage.damping[:N, None] * inputs
        rates = float(np.sum(inputs * (0.5 * Ru - stage.r[:N])))
        return float(self.beta @ state) + dt**2 * rates


def _hessian_indices(n: int, N: int) -> tuple[np.ndarray, np.ndarray]:
    """Where H's entries come from and where its diagonal blocks lie: H as one gather from
    the running sums T (N, n, n), H[i·n + a, j·n + b] = T[max(i, j), a, b] (flat indices
    into T), and the flat indices of H's diagonal blocks, block by block."""
    block = np.maximum.outer(np.arange(N), np.arange(N))
    a, b = np.arange(n)[:, None], np.arange(n)[None, :]
    gather = (block[:, None, :, None] * n * n + a[None, :, None, :] * n + b[None, None, :, :]).reshape(-1)
    at = np.arange(N)[:, None, None] * n  # each block's first row and column
    return gather, ((at + a) * N * n + at + b).reshape(-1)
