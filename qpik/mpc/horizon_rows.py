r"""The rows of the condensed QP beyond the joint structure: every constraint's other terms.

On the inputs :math:`U = (u_0, \dots, u_{N-1})`, with :math:`x_k = q_0 + \Delta t\sum_{i<k}
u_i`:

- the first stage's rows (exact): :math:`l_0 \le C_0 u_0 \le u_0`, numeric rows included;
- a bound piece p of joint j at stage k ≥ 1 (:mod:`qpik.mpc.terms`), linearised along the
  plan: :math:`u_{k,j} - \Delta t\,\partial_q p \sum_{i<k} u_i - \partial_{\dot q_{prev}} p\,
  u_{k-1} \ge p - \partial_q p\,(\bar x_k - q_0) - \partial_{\dot q_{prev}} p\,\bar u_{k-1}`
  (≤ for an upper piece);
- a row of stage k ≥ 1 along the plan: :math:`l_k \le C_k u_k \le u_k`.

A row that no input within the bounds (the first input's box, the rates) can break is
implied and left out; of the others each predicted stage keeps the ``per_stage`` that
the bounds threaten most (:math:`l - \min_{box} c^T U`), the first stage all of its own.
When no row is left, the QP is the joint structure alone (see :mod:`qpik.mpc.lq`).

Softening (rows with a hard floor below their demand: a collision pair's way back out),
as the per-step controller's: first each demand is cut to the most the inputs admit,
:math:`\max c^T U` over the first input's box widened by :math:`k\,a\Delta t` at stage k
(the rate-change limits) within the rates, but not below its floor
(:meth:`HorizonRows.soften_to_reach`); then to the floors alone (:meth:`HorizonRows.soften`).

Relaxing, as the per-step controller's (:meth:`HorizonRows.relax_first`): the first
stage's relaxable rows are widened to admit one first input :math:`u_0^\circ` in its box,
the one that meets them as nearly as the box allows (:mod:`qpik.collision.shortfall`),
standing still (the box's rate nearest 0) where that fails, with :data:`_ROOM` to spare.
Each row widened to its own reach over the box would admit some input alone, but the
rows together may admit none.
"""

from __future__ import annotations

import numpy as np

from qpik.active_rows import row_range
from qpik.collision.shortfall import Shortfall
from qpik.exceptions import InfeasibleError
from qpik.mpc.terms import StageTerms
from qpik.solvers.base import QP

_NONE = np.zeros(0, dtype=int)  # no rows chosen
# a relaxed row admits its command with this room (its units: m/s for a collision row,
# 1 µm a 10 ms step): met exactly at a corner of the box, the rows and bounds active
# there outnumber the inputs, and DAQP's active set, or PIQP with 1e-6 of room, then
# reports the QP infeasible
_ROOM = 1e-4


class HorizonRows:
    """The extra rows of a horizon of ``N`` stages (module docstring), written into a
    condensed QP's rows from ``start`` on by :meth:`write`."""

    def __init__(self, terms: StageTerms, N: int, per_stage: int) -> None:
        self.terms, self.N, self.n, self.per_stage = terms, N, terms.n, per_stage
        self.first = terms.row_count + terms.numeric_C.shape[0]
        self.capacity = self.first + (N - 1) * per_stage
        self._floor = np.full(self.capacity, np.nan)
        self._relaxable, self._labels = terms.relaxable, terms.labels
        self._shortfall = Shortfall()  # the first input a relaxed first stage admits
        self._used = np.zeros(self.capacity, dtype=bool)  # the rows written by the last write
        self._start = 0
        self._C = np.zeros((self.capacity, N * self.n))  # the last write's rows (a view of C)
        self._bounds = (np.zeros((N, self.n)), np.zeros((N, self.n)))  # and its bounds on U

    def write(
        self,
        q0: np.ndarray,
        previous: np.ndarray,
        states: np.ndarray,
        inputs: np.ndarray,
        lb: np.ndarray,
        ub: np.ndarray,
        C: np.ndarray,
        l: np.ndarray,
        u: np.ndarray,
        start: int,
    ) -> int:
        """Write, from row ``start`` of C, l, u, the rows along the plan (states (N+1, n),
        inputs (N, n), after the command ``previous``) that the bounds (lb, ub: on U) do
        not imply; how many."""
        N, n, terms = self.N, self.n, self.terms
        self._start = start
        block = slice(start, start + self.capacity)
        C_, l_, u_ = C[block], l[block], u[block]
        C_[self._used] = 0.0
        l_[:], u_[:] = -np.inf, np.inf
        self._floor[:] = np.nan
        self._used[:] = False
        low, high = lb.reshape(N, n), ub.reshape(N, n)
        self._C, self._bounds = C_, (low, high)
        Cs, ls, us, floors = terms.rows()
        if terms.numeric:
            terms.fill_numeric(q0, previous)
        self._write_first(Cs[0], ls[0], us[0], floors[0], low[0], high[0], C_, l_, u_)
        if N > 1:
            self._write_rows(Cs, ls, us, floors, low, high, C_, l_, u_)
            self._write_pieces(q0, states, inputs, low, high, C_, l_, u_)
        return int(np.count_nonzero(self._used))

    def _write_first(
        self,
        Cs: np.ndarray,
        ls: np.ndarray,
        us: np.ndarray,
        floors: np.ndarray,
        low: np.ndarray,
        high: np.ndarray,
        C: np.ndarray,
        l: np.ndarray,
        u: np.ndarray,
    ) -> None:
        terms = self.terms
        rows = np.concatenate([Cs, terms.numeric_C]) if terms.numeric else Cs
        lower = np.concatenate([ls, terms.numeric_l]) if terms.numeric else ls
        upper = np.concatenate([us, terms.numeric_u]) if terms.numeric else us
        floor = np.concatenate([floors, np.full(terms.numeric_l.size, np.nan)]) if terms.numeric else floors
        least, most = row_range(rows, low, high)
        keep = np.flatnonzero((lower > least + 1e-12) | (upper < most - 1e-12))
        C[keep, : self.n] = rows[keep]
        l[keep], u[keep], self._floor[keep] = lower[keep], upper[keep], floor[keep]
        self._used[keep] = True

    def _write_rows(
        self,
        Cs: np.ndarray,
        ls: np.ndarray,
        us: np.ndarray,
        floors: np.ndarray,
        low: np.ndarray,
        high: np.ndarray,
        C: np.ndarray,
        l: np.ndarray,
        u: np.ndarray,
    ) -> None:
        if not Cs.shape[1]:
            return
        n = self.n
        least, most = row_range(Cs[1:], low[1:, None, :], high[1:, None, :])
        threat = np.maximum(ls[1:] - least, most - us[1:])
        slots, k, j = self._assign(threat)
        C[slots[:, None], k[:, None] * n + np.arange(n)] = Cs[k, j]
        l[slots], u[slots], self._floor[slots] = ls[k, j], us[k, j], floors[k, j]

    def _write_pieces(
        self,
        q0: np.ndarray,
        states: np.ndarray,
        inputs: np.ndarray,
        low: np.ndarray,
        high: np.ndarray,
        C: np.ndarray,
        l: np.ndarray,
        u: np.ndarray,
    ) -> None:
        terms, N, n, dt = self.terms, self.N, self.n, self.terms.dt
        if not terms.m:
            return
        P, Pq, Pp = terms.pieces()
        P, Pq, Pp = P[1:], Pq[1:], Pp[1:]  # stages 1..N-1 (stage 0's are in the first box)
        before = inputs[:-1]  # the input before stage k
        offset = states[1:N] - q0
        bound = P - np.einsum("kmn,kn->km", Pq, offset) - np.einsum("kmn,kn->km", Pp, before)
        # the worst each piece's row can meet within the bounds: its own input at its
        # bound, the earlier inputs as far as the rates go (the sum of their widths)
        width = np.maximum(np.abs(low), np.abs(high))
        reach = np.cumsum(width, axis=0)[:-1]  # Σ_{i<k} of each joint's width, k = 1..N-1
        with np.errstate(invalid="ignore"):
            spread = dt * np.einsum("kmn,kn->km", np.abs(Pq), reach) + np.einsum(
                "kmn,kn->km", np.abs(Pp), width[:-1]
            )
        spread = np.nan_to_num(spread, nan=np.inf)
        joint, lower = terms.piece_joint, terms.piece_lower
        own_low, own_high = low[1:, joint], high[1:, joint]
        threat = np.where(lower, bound - (own_low - spread), (own_high + spread) - bound)
        threat = np.where(np.isfinite(bound), threat, -np.inf)
        slots, stage, m = self._assign(threat)
        if not slots.size:
            return
        # the piece of stage k: u_k - dt·∂q p·Σ_{i<k} u_i - ∂qd_prev p·u_{k-1} (its slots are zero)
        rows = np.zeros((slots.size, N, n))
        before = np.arange(N)[None, :] < stage[:, None]
        rows -= dt * Pq[stage - 1, m][:, None, :] * before[:, :, None]
        rows[np.arange(slots.size), stage - 1] -= Pp[stage - 1, m]
        rows[np.arange(slots.size), stage, joint[m]] += 1.0
        C[slots] = rows.reshape(slots.size, N * n)
        value, low_side = bound[stage - 1, m], lower[m]
        l[slots[low_side]], u[slots[~low_side]] = value[low_side], value[~low_side]

    def _assign(self, threat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(slots, stages k ≥ 1, indices) of the threatened candidates (threat: (N-1,
        candidates) for stages 1..N-1), the worst of each stage first, into the free rows of
        its stage's share; the rest are left out. Array operations over every stage at once:
        far from every limit no candidate is threatened and this is one comparison."""
        hot = threat > 1e-12
        if not hot.any():
            return _NONE, _NONE, _NONE
        stage, index = np.nonzero(hot)
        order = np.lexsort((-threat[stage, index], stage))  # by stage, the worst first (stable)
        stage, index = stage[order], index[order]
        rank = np.arange(stage.size) - np.searchsorted(stage, stage)  # place within its stage
        free = ~self._used[self.first :].reshape(-1, self.per_stage)
        # each stage's free rows in order, then its taken ones
        places = np.argsort(~free, axis=1, kind="stable")
        fits = rank < np.count_nonzero(free, axis=1)[stage]
        stage, index, rank = stage[fits], index[fits], rank[fits]
        slots = self.first + stage * self.per_stage + places[stage, rank]
        self._used[slots] = True
        return slots, stage + 1, index

    def soften_to_reach(self, l: np.ndarray) -> bool:
        """Cut every demand above its hard floor to the most the inputs admit (module
        docstring), not below the floor; whether any was cut."""
        block = l[self._start : self._start + self.capacity]
        soft = np.flatnonzero(~np.isnan(self._floor) & (block > self._floor))
        if not soft.size:
            return False
        low, high = self._bounds
        change = self.terms.structure.a * self.terms.dt  # inf where a joint's rate change is free
        widened = np.arange(self.N)[:, None] * np.where(np.isfinite(change), change, 0.0)
        free = ~np.isfinite(change)
        least = np.where(free, low, np.maximum(low, low[0] - widened))
        most = np.where(free, high, np.minimum(high, high[0] + widened))
        reach = row_range(self._C[soft], least.reshape(-1), most.reshape(-1))[1]
        cut = np.maximum(self._floor[soft], np.minimum(block[soft], reach))
        changed = bool(np.any(cut < block[soft]))
        block[soft] = cut
        return changed

    def soften(self, l: np.ndarray) -> bool:
        """Cut every demand above its hard floor to the floor; whether there was one."""
        block = l[self._start : self._start + self.capacity]
        soft = ~np.isnan(self._floor) & (block > self._floor)
        block[soft] = self._floor[soft]
        return bool(soft.any())

    def drop_predictions(self, l: np.ndarray, u: np.ndarray) -> None:
        """Switch off the rows past the first stage."""
        dropped = slice(self._start + self.first, self._start + self.capacity)
        l[dropped], u[dropped] = -np.inf, np.inf

    def relax_first(
        self, C: np.ndarray, l: np.ndarray, u: np.ndarray, lb: np.ndarray, ub: np.ndarray
    ) -> bool:
        """Widen the first stage's rows of relaxable constraints to admit the first input in
        its box that comes closest to meeting them, else the box's rate nearest standing
        still (module docstring); whether there were any."""
        relaxable = self._relaxable
        if not relaxable.any():
            return False
        n, rows = self.n, slice(self._start, self._start + self.first)
        low, high = lb[:n], ub[:n]
        first = QP(
            np.eye(n), np.zeros(n), low, high, C[rows, :n], l[rows], u[rows], np.zeros((0, n)), np.zeros(0)
        )
        try:
            command = self._shortfall.closest(first, relaxable, low, high)
        except InfeasibleError:  # the rows that may not fall short exclude the whole box
            command = np.minimum(np.maximum(0.0, low), high)
        admitted = C[rows, :n] @ command
        l[rows] = np.where(relaxable, np.minimum(l[rows], admitted - _ROOM), l[rows])
        u[rows] = np.where(relaxable, np.maximum(u[rows], admitted + _ROOM), u[rows])
        return True

    def demanding(self, l: np.ndarray, u: np.ndarray) -> list[str]:
        """The constraints of the first stage's rows that exclude standing still."""
        rows = slice(self._start, self._start + self.first)
        ask = (l[rows] > 0.0) | (u[rows] < 0.0)
        return sorted({self._labels[i] for i in np.flatnonzero(ask)}) or ["the first input's box"]
