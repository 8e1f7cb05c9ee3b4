r"""Collision distances over the horizon, linearised along the plan.

For every stage k = 1..N the compiled collision rows of a
:class:`~qpik.constraints.CollisionAvoidance` (:mod:`qpik.collision.screening`: the
bounding-ball screen, the exact pieces of the pairs in range, unit rows) are evaluated
at the plan's state :math:`\bar x_k`, with the damper's gain at :math:`1/\Delta t`. A row
:math:`c^T\dot q \ge l` then says :math:`c^T (x - \bar x_k) \ge \Delta t\,l`: the
distance's linearisation at :math:`\bar x_k` stays above the minimum distance at
:math:`x_k` (and climbs back from below it, up to the constraint's recovery depth). In the
condensed inputs, :math:`x_k - \bar x_k = \Delta t\sum_{i<k} u_i - (\bar x_k - q_0)`.

Each stage keeps at most ``rows_per_stage`` rows, those that ask the most (largest
:math:`l`); the rest are dropped for that step. One compiled function serves every
stage (CasADi's ``map`` over the constraint's own rows function), so the horizon adds
no compile time. Obstacles stay where they are over the horizon (their twist enters
through the rows' approach term). Mesh pairs, which need python-fcl at every state,
are not supported over a horizon.
"""

from __future__ import annotations

import numpy as np

from qpik.compiled import CompiledFunction
from qpik.constraints.collision_avoidance import CollisionAvoidance
from qpik.context import BuildContext
from qpik.exceptions import InvalidInputError
from qpik.robot import Robot

_STEEP = 1e12  # 1/s: a gain this high makes the damper's gain min(gain, 1/dt) = 1/dt


class HorizonCollision:
    """The rows of one :class:`~qpik.constraints.CollisionAvoidance` over N stages, written
    into the last ``N * rows_per_stage`` rows of a condensed QP by :meth:`write`."""

    def __init__(
        self, robot: Robot, constraint: CollisionAvoidance, N: int, dt: float, rows_per_stage: int
    ) -> None:
        ctx, _ = BuildContext.for_owner(robot, constraint)
        built = constraint.build(ctx)
        if built.numeric is not None:
            raise InvalidInputError(
                f"the MPC cannot apply {constraint!r} over its horizon: its mesh pairs need python-fcl "
                "at every stage; exclude them or use primitives"
            )
        self.N, self.n, self.dt, self.per_stage = N, robot.n, dt, rows_per_stage
        self.constraint = constraint
        self.stage = None
        if built.stage is None:
            return
        owners = built.stage.owners
        self.stage = CompiledFunction(built.stage.function, jit=robot.jit, repeat=N)
        self._q, dt_in, self._qd, *self._params = self.stage.inputs
        dt_in[...] = dt
        self._owners = owners
        self._gain = constraint._slices["gain"]
        self._C = self.stage.outputs["C"]  # (N, rows, n)
        self._l = self.stage.outputs["l"][:, :, 0]
        self._used: list[int] = []

    @property
    def rows(self) -> int:
        """How many QP rows this takes."""
        return 0 if self.stage is None else self.N * self.per_stage

    def write(
        self,
        q0: np.ndarray,
        states: np.ndarray,
        inputs: np.ndarray,
        C: np.ndarray,
        l: np.ndarray,
        u: np.ndarray,
    ) -> None:
        """Evaluate the rows along the plan (states (N+1, n), inputs (N, n)) and write them
        into ``C``, ``l``, ``u`` (this constraint's block of the condensed QP's rows)."""
        if self.stage is None:
            return
        N, n, dt, R = self.N, self.n, self.dt, self.per_stage
        self._q[...] = states[1:]
        self._qd[...] = inputs
        for owner, rows in zip(self._owners, self._params, strict=True):
            rows[...] = owner.bind()
        self._params[0][:, self._gain] = _STEEP
        self.stage.trigger()
        for i in self._used:
            C[i] = 0.0
        l[:], u[:] = -np.inf, np.inf
        self._used = []
        offsets = states[1:] - q0
        for k in range(N):
            bounds = self._l[k]
            active = np.flatnonzero(np.isfinite(bounds))
            if active.size > R:
                active = active[np.argsort(bounds[active])[::-1][:R]]
            for slot, j in enumerate(active):
                i = k * R + slot
                c = self._C[k, j]
                C[i].reshape(N, n)[: k + 1] = dt * c  # x_{k+1} depends on inputs 0..k
                l[i] = dt * bounds[j] + c @ offsets[k]
                self._used.append(i)

    def relax(self, l: np.ndarray) -> None:
        """Drop the rows of stages 2..N (predictions), keeping the first stage's."""
        l[self.per_stage :] = -np.inf
