r"""Collision avoidance: keep the robot's shapes away from obstacles and from each other."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, Literal

import casadi as ca

from qpik._checks import non_negative
from qpik.collision.distance import piece_names
from qpik.collision.obstacle import Obstacle
from qpik.collision.pairs import Pair, collision_pairs
from qpik.collision.screening import rows_function
from qpik.constraints.base import Constraint, ConstraintRows, StagedRows
from qpik.context import BuildContext
from qpik.exceptions import InvalidInputError
from qpik.parameters import Parametrized, ScalarParameter

RECOVERY = 0.001  # m below min_distance within which a pair is pushed back out


class CollisionAvoidance(Constraint):
    r"""Rows on the joint rates that keep the signed distance d of every watched pair of
    shapes (:func:`~qpik.collision.collision_pairs`: the robot's geometry against
    ``obstacles``, and with ``self_collision`` against itself) at least
    ``min_distance`` :math:`d_s`: the velocity damper of Faverjon & Tournassoud (1987),

    .. math:: \dot d = n^T\big(J_b(p_b) - J_a(p_a)\big)\,\dot q + n^T v_b
              \ \ge\ -\gamma\,(d - d_s)

    with n the unit normal from shape a to shape b, :math:`p_a, p_b` the witness points,
    :math:`J(p) = J_v - [p - o]_\times J_\omega` the Jacobian of a point moving with its
    frame (zero for an obstacle) and :math:`v_b` an obstacle's velocity at its witness
    point (from its twist). ``gain`` γ (1/s, on q̇) sets how fast a pair may close in:
    the gap shrinks by at most a share :math:`\min(\gamma\Delta t, 1)` per step, so the
    distance approaches :math:`d_s` exponentially and never crosses it in the
    linearisation. The linearisation still errs at second order (a capsule turning
    while its witness point slides along it), so within :data:`RECOVERY` (1 mm) below
    :math:`d_s` the row asks for the way back in one step; deeper than that (a start in
    contact) the row only forbids approaching further, which never makes the QP
    infeasible by itself.

    Each pair gives one row per smooth piece of its distance
    (:func:`~qpik.collision.distance.pieces`: the closest points, and each capsule end
    against the other shape), which holds the distance at parallel contacts where the
    closest points jump. Pieces farther than ``influence_distance`` :math:`d_i` get
    :math:`l = -\infty`: the compiled problem keeps its shape, and only the pieces in
    range reach the QP (:mod:`qpik.active_rows`); ``max_pairs`` bounds how many
    (the closest win). Pairs whose bounding balls are farther apart than :math:`d_i`
    skip their exact distance (:mod:`qpik.collision.screening`).

    An obstacle moving into the arm can demand more than the arm can do. With
    ``on_infeasible="raise"`` the controller raises :class:`~qpik.InfeasibleError`
    naming the pairs; with ``"relax"`` it drops the obstacle's approach from those
    rows (the arm stops closing in but cannot be pushed) and solves again, and says so
    in ``controller.last.relaxed``. Joint position limits are never relaxed.
    """

    min_distance = ScalarParameter("min_distance")
    influence_distance = ScalarParameter("influence")
    gain = ScalarParameter("gain")

    def __init__(
        self,
        obstacles: Iterable[Obstacle] = (),
        self_collision: bool = True,
        min_distance: float = 0.005,
        influence_distance: float = 0.05,
        gain: float = 20.0,
        exclude: Iterable[tuple[str, str]] = (),
        include: Iterable[tuple[str, str]] = (),
        on_infeasible: Literal["raise", "relax"] = "raise",
        max_pairs: int | None = None,
    ) -> None:
        super().__init__()
        self.obstacles = tuple(obstacles)
        for obstacle in self.obstacles:
            if not isinstance(obstacle, Obstacle):
                raise InvalidInputError(
                    f"obstacles must be qpik.collision.Obstacle objects, got {obstacle!r}"
                )
        if len({o.name for o in self.obstacles}) != len(self.obstacles):
            raise InvalidInputError("obstacles need different names")
        low = non_negative(min_distance, "min_distance")
        high = non_negative(influence_distance, "influence_distance")
        if not low < high:
            raise InvalidInputError(f"min_distance ({low:g}) must be below influence_distance ({high:g})")
        if on_infeasible not in ("raise", "relax"):
            raise InvalidInputError(f"on_infeasible must be 'raise' or 'relax', got {on_infeasible!r}")
        self.self_collision = bool(self_collision)
        self.exclude: tuple[tuple[str, str], ...] = tuple((a, b) for a, b in exclude)
        self.include: tuple[tuple[str, str], ...] = tuple((a, b) for a, b in include)
        self.relaxable = on_infeasible == "relax"
        if max_pairs is not None and (
            not isinstance(max_pairs, int) or isinstance(max_pairs, bool) or max_pairs < 1
        ):
            raise InvalidInputError(f"max_pairs must be a positive integer or None, got {max_pairs!r}")
        self.max_pairs = max_pairs
        self.parameter("min_distance", low)
        self.parameter("influence", high)
        self.parameter("gain", non_negative(gain, "gain"))

    def parts(self) -> tuple[Parametrized, ...]:
        return self.obstacles

    def pairs(self, robot: Any) -> list[Pair]:
        """The pairs this constraint watches on ``robot``."""
        return collision_pairs(
            robot, self.obstacles, self.self_collision, self.min_distance, self.exclude, self.include
        )

    def build(self, ctx: BuildContext) -> ConstraintRows:
        pairs = self.pairs(ctx.robot)
        if not pairs:
            return ConstraintRows()
        slots = [self._slices[name].start for name in ("min_distance", "influence", "gain")]
        function = rows_function(
            f"collide_{ctx.robot.name}", ctx.robot, pairs, self.obstacles, slots, self.parameter_count, _rate
        )
        labels = [
            f"{pair.name}{f' ({piece})' if piece else ''}"
            for pair in pairs
            for piece in piece_names(pair.a.shape, pair.b.shape)
        ]
        return ConstraintRows(
            stage=StagedRows(function, (self, *self.obstacles)), labels=labels, limit=self.max_pairs
        )

    def __repr__(self) -> str:
        return (
            f"CollisionAvoidance(obstacles={[o.name for o in self.obstacles]}, "
            f"self_collision={self.self_collision}, min_distance={self.min_distance:g})"
        )


def _rate(distance: ca.SX, params: ca.SX, dt: ca.SX) -> ca.SX:
    r"""The velocity damper's least :math:`\dot d` (params: d_s, influence, gain):
    :math:`-\gamma (d - d_s)` with :math:`\gamma = \min(\text{gain}, 1/\Delta t)` above
    :math:`d_s`; :math:`(d_s - d)/\Delta t` (back out in one step) down to
    :data:`RECOVERY` below it; 0 deeper."""
    gamma = ca.fmin(params[2], 1.0 / dt)
    gap = distance - params[0]
    return ca.if_else(gap >= 0, -gamma * gap, ca.if_else(gap > -RECOVERY, -gap / dt, 0.0))
