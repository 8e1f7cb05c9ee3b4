r"""Collision avoidance: keep the robot's shapes away from obstacles and from each other."""

from __future__ import annotations

import functools
import weakref
from collections.abc import Iterable
from typing import Any, Literal

import casadi as ca
import numpy as np

from qpik._checks import integer, non_negative
from qpik.collision.braking import SHARE, JointRates
from qpik.collision.dispatch import native_rows
from qpik.collision.distance import piece_names
from qpik.collision.fcl_rows import FclRows
from qpik.collision.obstacle import Obstacle
from qpik.collision.pairs import Pair, PairDistances, collision_pairs, measured
from qpik.collision.screening import NO_LIMIT, rows_function
from qpik.constraints.base import Constraint, ConstraintRows, NumericRows, StagedRows
from qpik.context import BuildContext
from qpik.exceptions import InvalidInputError
from qpik.parameters import Parametrized, ScalarParameter

RECOVERY = 0.001  # m below min_distance within which a self pair is asked back out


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
    linearisation. With joint acceleration limits in the problem
    (:class:`~qpik.constraints.JointAccelerationLimits`) a pair may also approach no
    faster than it can still brake before :math:`d_s` (see :func:`_rate`).

    Only "do not approach" is hard. Inside :math:`d_s` (a start in contact, an obstacle
    that appeared there, a second-order error of the linearisation) a pair's row forbids
    approaching further, which standing still always meets, and asks softly for the way
    back out at the same rate γ: a step whose joints cannot give what the rows demand
    (the way out, or the second-order correction below) gets, row by row, the most the
    joint bounds admit, and where even that conflicts, the hard floors alone
    (:class:`~qpik.Controller`, ``last.softened``). A self pair that is closer than
    :math:`d_s` wherever the arm is (two links beside one joint) keeps its own floor
    (:attr:`~qpik.collision.Pair.floor`, found when the pairs are chosen).

    Each pair gives one row per smooth piece of its distance
    (:func:`~qpik.collision.distance.pieces`: the closest points, and each capsule end
    against the other shape), which holds the distance at parallel contacts where the
    closest points jump. Pieces farther than ``influence_distance`` :math:`d_i` get
    :math:`l = -\infty`: the compiled problem keeps its shape, and only the pieces in
    range reach the QP (:mod:`qpik.active_rows`); ``max_pairs`` bounds how many
    (the closest win). Pairs whose bounding balls are farther apart than :math:`d_i`
    skip their exact distance, and pieces within 5 mm of :math:`d_s` correct their
    linearisation at second order from the last command (:mod:`qpik.collision.screening`).
    Convex meshes, cylinders and two boxes get the same rows from compiled GJK
    (:mod:`qpik.collision.convex`); non-convex meshes (and every such pair where no C
    compiler is found) from python-fcl's witness points, through the same row formulas
    (:mod:`qpik.collision.fcl_rows`).

    An obstacle moving into the arm can demand more than the arm can do (its hard floor
    asks the arm to retreat as fast as it comes). With velocity or acceleration limits in
    the problem a floor asks at most half of what they admit (the retreat the arm can
    reach in a step, and at most half its fastest), the rest of the way out being a
    demand, so such a step is softened and says so (``last.softened``); an obstacle that
    outruns even that (faster than the pair's fastest retreat :math:`\sum_j |r_j| v_j`, or
    pushing the arm into its joint limits), or rows that conflict, leave no command: then
    ``on_infeasible`` decides. With ``on_infeasible="raise"`` the
    controller raises :class:`~qpik.InfeasibleError` naming the pairs whose rows demand
    motion; with ``"relax"`` it widens those rows to admit the command that comes
    closest to meeting them within the joint bounds (:mod:`qpik.collision.shortfall`: a
    pair no command keeps from approaching brakes as hard as the joints allow) and solves
    again, and says so in ``controller.last.relaxed``. Joint position limits are never
    relaxed.

    Args:
        obstacles: the obstacles (:class:`~qpik.collision.Obstacle`, different names);
            fixed after the build.
        self_collision: also keep the robot's own shapes apart (shapes not on neighbouring
            frames, less the pairs the robot disables and those that sampling finds never
            close).
        min_distance: :math:`d_s` ≥ 0, m (live).
        influence_distance: :math:`d_i` > ``min_distance``, m: pieces farther apart get no
            row (live).
        gain: γ ≥ 0, 1/s (live).
        exclude: pairs of shape names (the robot's geometry, obstacles) never checked.
        include: pairs of shape names checked even where the defaults leave them out.
        on_infeasible: ``"raise"`` (:class:`~qpik.InfeasibleError`) or ``"relax"`` (widen
            the rows to admit the command nearest to meeting them).
        max_pairs: at most this many pairs in range reach the QP (the closest), or None.

    Raises:
        InvalidInputError: an obstacle that is not an :class:`~qpik.collision.Obstacle`,
            two obstacles of one name, ``min_distance`` not below ``influence_distance``,
            a negative distance or gain, or a bad ``on_infeasible`` or ``max_pairs``.
    """

    fixed_after_build = ("obstacles", "self_collision", "exclude", "include", "relaxable", "max_pairs")

    min_distance = ScalarParameter()
    influence_distance = ScalarParameter()
    gain = ScalarParameter()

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
        name: str | None = None,
    ) -> None:
        super().__init__(name)
        self._monitors: weakref.WeakKeyDictionary[Any, PairDistances] = weakref.WeakKeyDictionary()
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
        if max_pairs is not None:
            integer(max_pairs, "max_pairs (None: no limit)", 1)
        self.max_pairs = max_pairs
        self.parameter("min_distance", low)
        self.parameter("influence_distance", high)
        self.parameter("gain", non_negative(gain, "gain"))

    def parts(self) -> tuple[Parametrized, ...]:
        return self.obstacles

    def pairs(self, robot: Any) -> list[Pair]:
        """The pairs this constraint watches on ``robot``.

        Args:
            robot: the robot, with its collision geometry.

        Returns:
            list[Pair]: the watched pairs of shapes.

        Raises:
            InvalidInputError: the robot's collision model is incomplete
                (:meth:`qpik.Robot.check_geometry`).
        """
        return collision_pairs(
            robot, self.obstacles, self.self_collision, self.min_distance, self.exclude, self.include
        )

    def violation(self, robot: Any, q: np.ndarray) -> float:
        """How far (m) the closest watched pair is inside ``min_distance`` at ``q``, 0 when
        none is (the obstacles at their current poses).

        Args:
            robot: the robot.
            q: joint positions, shape ``(n,)`` (rad or m).

        Returns:
            float: ≥ 0, m.
        """
        distances = self._monitors.get(robot)
        if distances is None:
            distances = PairDistances(
                robot, self.obstacles, self.self_collision, self.min_distance, self.exclude, self.include
            )
            self._monitors[robot] = distances
        values = distances.values(q)
        return max(0.0, self.min_distance - float(values.min())) if values.size else 0.0

    def build(self, ctx: BuildContext) -> ConstraintRows:
        pairs = self.pairs(ctx.robot)
        # compiled: closed forms, and convex shapes through compiled GJK where C compiles
        closed = [p for p in pairs if measured(p)]
        numeric = [p for p in pairs if not measured(p)]
        if not pairs:
            return ConstraintRows()
        stage = None
        rates = JointRates.of(ctx.limits, ctx.robot.n)
        if closed:
            slots = [self._slices[name].start for name in ("min_distance", "influence_distance", "gain")]
            plan = rows_function(
                f"collide_{ctx.robot.name}",
                ctx.robot,
                closed,
                self.obstacles,
                slots,
                self.parameter_count,
                _rate,
                rates,
            )
            owners = (self, *self.obstacles)
            native = functools.partial(native_rows, plan)
            stage = StagedRows(plan.function, owners, native, split=(plan.prelude, plan.rest))
        rows = self._numeric_rows(ctx.robot, numeric, rates) if numeric else None
        labels = [  # the staged rows, then the numeric ones
            f"{pair.name}{f' ({piece})' if piece else ''}"
            for pair in (*closed, *numeric)
            for piece in piece_names(pair.a.shape, pair.b.shape)
        ]
        return ConstraintRows(stage=stage, numeric=rows, labels=labels, limit=self.max_pairs)

    def _numeric_rows(self, robot: Any, pairs: list[Pair], rates: JointRates) -> NumericRows:
        """Rows for the pairs nothing compiled measures (:mod:`qpik.collision.fcl_rows`:
        python-fcl's witness points, the compiled rows' definition), written at every step."""

        def values() -> np.ndarray:
            return np.array([self.min_distance, self.influence_distance, self.gain])

        rows = FclRows(robot, pairs, values, _rate, rates)
        return NumericRows(rows.count, rows.fill)

    def __repr__(self) -> str:
        return (
            f"CollisionAvoidance(obstacles={[o.name for o in self.obstacles]}, "
            f"self_collision={self.self_collision}, min_distance={self.min_distance:g})"
        )


def _rate(distance: ca.SX, params: ca.SX, dt: ca.SX, braking: ca.SX, obstacle: bool) -> tuple[ca.SX, ca.SX]:
    r"""The least :math:`\dot d` of a piece (params: :math:`d_s`, influence, gain), as a hard
    floor and a demand, with :math:`\gamma = \min(\text{gain}, 1/\Delta t)`.

    Above :math:`d_s` both are the velocity damper :math:`-\gamma (d - d_s)` and, where the
    piece's braking deceleration β is finite (joint acceleration limits in the problem),
    also :math:`-\max\big(0, \sqrt{2\beta' g} - \beta'\Delta t/2\big)` with
    :math:`g = d - d_s` and :math:`\beta' = \kappa\beta`
    (κ = :data:`~qpik.collision.braking.SHARE`, an eighth): the fastest approach from which
    braking at β' in steps of Δt stops at :math:`d_s`, the bound
    :class:`~qpik.constraints.JointAccelerationLimits` puts on a joint's rate towards its
    limit, applied to the distance. An eighth of β: the damper's own speed limit
    :math:`\gamma g` must be followable too (tracking it down takes the deceleration
    :math:`\gamma^2 g`, below 2β' wherever :math:`\gamma g` is the smaller of the two);
    the rows of several pairs in range share the joints' deceleration, which each β
    counts whole; and a joint braking before its position limit
    (:class:`~qpik.constraints.JointAccelerationLimits`' braking bound, at its full
    :math:`a_j`) takes its share of β whichever way that moves the pair. Measured
    (``benchmarks/soak.py --collision``, 3,000 hostile steps at full speed): with β/2 the
    UR5e went 14 mm into a static box; with β/4 the weighted set-up held, but with the
    posture at priority 1 the UR5e went 13.3 mm in (its shoulder braking at its position
    limit drove the wrist into the box, which no command could then keep out) and the
    Panda 51.9 mm into a drifting ball; with β/8 every row holds.

    :math:`\dot d = r^T\dot q - w` is the rate relative to the obstacle (w its approach
    along the normal, from its twist), so against an obstacle closing in at w the floor
    asks :math:`r^T\dot q \ge w - \sqrt{2\beta' g} + \beta'\Delta t/2`: the arm starts to
    retreat once :math:`\sqrt{2\beta' g} < w`, from :math:`g \approx w^2/(2\beta')`, and
    reaches the retreat speed w after :math:`w/\beta'`, as the relative speed brakes to 0
    at :math:`d_s`; below :math:`d_s` it keeps retreating at w (floor 0). For that the pair
    must be watched from that gap on, which the braking room does
    (:mod:`qpik.collision.braking`: the obstacle's travel over the arm's reaction time).
    Where the joints cannot give the floor in a step (:mod:`qpik.collision.screening`'s
    piece rows cap it at half what the acceleration and velocity limits admit), the step
    says so (``last.softened``); an obstacle faster than :math:`\sum_j |r_j| v_j` outruns
    the arm whatever it does.

    Below :math:`d_s` (a start inside, an obstacle that appeared there, a linearisation
    that erred) the floor is 0, no approach, which standing still always meets, and the
    demand is :math:`\gamma (d_s - d)`: back out exponentially. A step that cannot give the
    demand gets what its joints admit (see :class:`~qpik.Controller`). For a pair of the
    robot's own shapes that demand holds only within :data:`RECOVERY` of :math:`d_s`,
    where a linearisation's error puts it: deeper, the pair was there from the start (a
    link model that overlaps its neighbour in much of the joint space), and backing it
    out would make the arm leave its task to fold away (the UR10's fitted capsules,
    base and upper arm 4 mm into each other at home: 0.6 m of tracking error); it only
    may not come closer."""
    gamma = ca.fmin(params[2], 1.0 / dt)
    gap = distance - params[0]
    share = SHARE * braking  # β'
    stop = ca.fmax(0.0, ca.sqrt(2.0 * share * ca.fmax(gap, 0.0)) - 0.5 * share * dt)
    outside = ca.fmax(-gamma * gap, ca.if_else(braking < NO_LIMIT, -stop, -ca.inf))
    back = -gamma * gap if obstacle else ca.if_else(gap > -RECOVERY, -gamma * gap, 0.0)
    return ca.if_else(gap >= 0, outside, 0.0), ca.if_else(gap >= 0, outside, back)
