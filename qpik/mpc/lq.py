r"""The horizon as a box-bounded linear-quadratic problem, for :mod:`qpik.mpc.riccati`.

Two forms, chosen by the limits:

- with acceleration limits on every joint: state :math:`z_k = (q_k, \dot q_{k-1})`, input
  the rate change :math:`w_k = \dot q_k - \dot q_{k-1}`, bounded by :math:`\pm a\Delta t`:

  .. math:: z_{k+1} = \begin{bmatrix} I & \Delta t I\\ 0 & I\end{bmatrix} z_k
            + \begin{bmatrix}\Delta t I\\ I\end{bmatrix} w_k

- with none: state :math:`q_k`, input :math:`\dot q_k` bounded by :math:`\pm v`.

The stage costs are those of the condensed QP (:mod:`qpik.mpc.condensed`) written on the
states: :math:`\tfrac12 x^T (\beta M/\Delta t^2) x - (\beta (M\bar x + v)/\Delta t^2)^T x` on
each :math:`q_k`, :math:`\tfrac12 \dot q^T D \dot q - r^T\dot q` on each rate. The other rows of
the horizon (rates in the first form, positions, stopping room) are checked by
:meth:`HorizonLQ.implied`: each is implied by the input bounds when no input sequence
within them could break it (the reachable interval, from the current rate and state, lies
inside the row's bounds). Far from the limits they all are, and the box-bounded problem
is the whole QP.
"""

from __future__ import annotations

import numpy as np

from qpik.mpc.riccati import BoxLQ
from qpik.mpc.stage import StageModel
from qpik.mpc.terms import JointStructure


class HorizonLQ:
    """The LQ form of a horizon of ``N`` stages (module docstring), or ``usable`` False when
    the limits fit neither form (acceleration limits on some joints only) or there is
    no C compiler."""

    def __init__(self, n: int, N: int, dt: float, limits: JointStructure) -> None:
        self.n, self.N, self.dt, self.limits = n, N, dt, limits
        finite = np.isfinite(limits.a)
        self.braked = bool(finite.all())
        I, Z = np.eye(n), np.zeros((n, n))
        if self.braked:
            A, B = np.block([[I, dt * I], [Z, I]]), np.vstack([dt * I, I])
        else:
            A, B = I, dt * I
        self.box = BoxLQ(N, A, B)
        self.usable = self.box.available and (self.braked or not finite.any())
        self._step = limits.a * dt if self.braked else limits.v
        if self.usable:
            self.box.lo[...], self.box.hi[...] = -self._step, self._step
        stop = np.isfinite(limits.v) & (np.isfinite(limits.lo) | np.isfinite(limits.hi))
        self._stop = np.where(stop, limits.v / np.where(finite, limits.a, 1.0), 0.0)
        self._state, self._rate = np.zeros(n), np.zeros(n)  # implied()'s inputs, bound once
        arrays = (limits.lo, limits.hi, limits.v, limits.a, self._stop, self._state, self._rate)
        self._implied_args = [x.ctypes.data for x in arrays]

    def implied(self, q0: np.ndarray, qd_prev: np.ndarray) -> bool:
        r"""Whether every row of the horizon besides the input bounds holds for every input
        sequence within them (one C call). The reachable positions after k steps, from
        the current rate with rate changes of at most :math:`a\Delta t`, are
        :math:`q_0 + \Delta t k \dot q_{prev} \pm a\Delta t^2 k(k+1)/2`: their bounds are
        convex and concave in k, so k = 1 and k = N decide; the rates reach at most
        :math:`|\dot q_{prev}| + N a \Delta t`."""
        library = self.box.library
        assert library is not None
        self._state[...], self._rate[...] = q0, qd_prev
        return bool(library.qpik_box_implied(self.n, self.N, self.dt, int(self.braked), *self._implied_args))

    def solve(
        self,
        q0: np.ndarray,
        qd_prev: np.ndarray,
        first: tuple[np.ndarray, np.ndarray],
        guess: np.ndarray,
        stage: StageModel,
    ) -> tuple[np.ndarray, float] | None:
        r"""The optimal inputs (N, n) and the Gauss–Newton model's cost (the horizon's units),
        for the stage terms evaluated along the plan the stage model holds (its ``scale``
        holding :math:`\beta_k/\Delta t^2`), the first input within its box ``first``
        (lb, ub), warm-started from ``guess`` (N, n); None when the box leaves the first
        input no room, the warm start is crowded at the bounds or the method did not
        converge."""
        n, N, box = self.n, self.N, self.box
        low, high = first
        if self.braked:
            low, high = low - qd_prev, high - qd_prev
        box.lo[0] = np.maximum(-self._step, low)
        box.hi[0] = np.minimum(self._step, high)
        if np.any(box.lo[0] > box.hi[0]):
            return None
        if self.braked:
            box.Q[:, :n, :n], box.Q[:, n:, n:] = stage.Qx[1:], stage.D[:N]
            box.q[:, :n], box.q[:, n:] = stage.qx[1:], stage.r[:N]
            box.q[:, n:] *= -1.0
            box.z0[:n], box.z0[n:] = q0, qd_prev
            np.subtract(guess[1:], guess[:-1], out=box.w[1:])
            box.w[0] = guess[0] - qd_prev
            box.w[-1] = 0.0  # the shifted plan's new last stage keeps its rate: a warm start off the bounds
        else:
            box.Q[...], box.q[...], box.R[...] = stage.Qx[1:], stage.qx[1:], stage.D[:N]
            np.negative(stage.r[:N], out=box.r)
            box.z0[...] = q0
            box.w[...] = guess
        if not box.solve():
            return None
        inputs = box.z[1:, n:].copy() if self.braked else box.w.copy()
        dt2 = self.dt**2
        return inputs, dt2 * box.cost + float(stage.scale[1:, 0] @ stage.offset[1:]) * dt2
