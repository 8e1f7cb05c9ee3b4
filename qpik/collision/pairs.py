r"""Which shapes to keep apart, and their distances.

:func:`collision_pairs` lists the pairs a collision constraint watches: every robot
shape against every obstacle, and with ``self_collision`` the robot's shapes against
each other, minus

- pairs on the same body or on neighbouring bodies (no shaped frame between them on
  the chain: a joint's two sides touch by construction),
- pairs that always touch (closer than ``min_distance`` in at least 95 % of
  random configurations and in contact in some, such as a wrist's three short links)
  or never come close (never within 0.1 m in any of them), found by sampling the
  joint space (2000 configurations, fixed seed, within the joint limits) as MoveIt's
  setup assistant does, cached per model,
- the pairs of frames the robot was told to leave out
  (:meth:`~qpik.Robot.disable_collisions`, an SRDF's ``<disable_collisions>``),
- the ``exclude`` pairs (shape names, both orders),

plus the ``include`` pairs whatever the sampling said. A pair closer than
``min_distance`` in 95 % of the samples but never in contact (two links beside one
joint: the UR arms' base and upper arm, 19 mm apart wherever the arm is) cannot be
held at ``min_distance``: it is kept with its own :attr:`Pair.floor`, the least
distance sampled, which the constraint holds instead. :class:`PairDistances`
evaluates every listed pair at a configuration; :func:`distances` is the one-call
form.
"""

from __future__ import annotations

import itertools
import threading
import weakref
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from qpik._checks import joint_vector
from qpik.collision.convex import compiles, contact_function, shape_data
from qpik.collision.distance import Contact, Distance, contact
from qpik.collision.distance import closed_form as closed_form_of
from qpik.collision.geometry import LinkGeometry
from qpik.collision.mesh import mesh_distance
from qpik.collision.obstacle import Obstacle
from qpik.collision.shapes import Capsule, Sphere
from qpik.exceptions import InvalidInputError

SAMPLES = 2000
NEVER_CLOSE = 0.1  # m: a pair never this close in any sample is left out
ALWAYS_TOUCHING = 0.95  # share of the samples in which a pair left out is in contact


@dataclass(frozen=True, eq=False)
class Pair:
    """Two shapes to keep apart: ``a`` on the robot, ``b`` on the robot or an obstacle.
    ``floor`` (m), for a self pair that is always closer than the minimum distance (two
    links beside one joint, say): the closest it came over the sampled configurations,
    which it keeps instead of the minimum distance; None for the others.

    Args:
        a: a shape on the robot.
        b: a shape on the robot, or an obstacle.
        floor: m, or None.
    """

    a: LinkGeometry
    b: LinkGeometry | Obstacle
    floor: float | None = None

    @property
    def name(self) -> str:
        """``"<a>–<b>"``, the two shapes' names."""
        return f"{self.a.name}–{self.b.name}"


@dataclass(frozen=True)
class PairDistance(Distance):
    """A :class:`~qpik.collision.Distance` of the pair named ``a``–``b``.

    Attributes:
        distance (float): the signed distance, m.
        point_a (numpy.ndarray): the witness point on a, shape ``(3,)``, world frame, m.
        point_b (numpy.ndarray): the witness point on b, shape ``(3,)``, world frame, m.
        normal (numpy.ndarray): the unit normal from a to b, shape ``(3,)``.
        a (str): the first shape's name.
        b (str): the second shape's name.
    """

    a: str = ""
    b: str = ""


_ROUND = (Sphere, Capsule)


def closed_form(pair: Pair) -> bool:
    """Whether the pair's distance has a closed form here
    (:func:`qpik.collision.distance.closed_form`)."""
    return closed_form_of(pair.a.shape, pair.b.shape)


def pose(chain: Any, item: LinkGeometry | Obstacle, obstacle_pose: ca.SX | None = None) -> ca.SX:
    """The world pose (SX) of a robot shape, or of an obstacle given its pose symbol (16,
    row-major)."""
    if isinstance(item, Obstacle):
        assert obstacle_pose is not None
        return ca.reshape(obstacle_pose, 4, 4).T
    return chain.pose(item.frame) @ ca.DM(item.offset)


def placed(robot: Any, item: LinkGeometry | Obstacle, q: np.ndarray) -> np.ndarray:
    """The world pose (4×4, numeric) of a robot shape at ``q``, or of an obstacle now."""
    return item.pose if isinstance(item, Obstacle) else robot.fk(q, item.frame) @ item.offset


def collision_pairs(
    robot: Any,
    obstacles: Sequence[Obstacle] = (),
    self_collision: bool = True,
    min_distance: float = 0.0,
    exclude: Iterable[tuple[str, str]] = (),
    include: Iterable[tuple[str, str]] = (),
) -> list[Pair]:
    """The pairs to watch on ``robot`` (see the module docstring).

    Args:
        robot: the robot, with its collision geometry.
        obstacles: the obstacles, each against every robot shape.
        self_collision: also the robot's shapes against each other.
        min_distance: m, the distance the sampling judges "always touching" by.
        exclude: pairs of shape names never watched.
        include: pairs of shape names watched whatever the sampling says.

    Returns:
        list[Pair]: the watched pairs.

    Raises:
        InvalidInputError: the robot has no geometry, some of its shapes could not be loaded
            (naming the links and files, :meth:`~qpik.Robot.check_geometry`), or a pair in
            ``exclude`` or ``include`` does not name two shapes.
    """
    robot.check_geometry()
    geometry = robot.geometry
    if not geometry:
        raise InvalidInputError(f"{robot!r} has no collision geometry: attach shapes with robot.attach(...)")
    names = {g.name for g in geometry} | {o.name for o in obstacles}
    excluded, included = _name_pairs(exclude, names, "exclude"), _name_pairs(include, names, "include")
    pairs = [Pair(g, o) for g in geometry for o in obstacles]
    if self_collision:
        left_out = _neighbours(robot, geometry) | robot.disabled_collisions
        candidates = [
            Pair(a, b)
            for i, a in enumerate(geometry)
            for b in geometry[i + 1 :]
            if a.frame != b.frame and frozenset((a.frame, b.frame)) not in left_out
        ]
        # sampling prunes the pairs with a closed or compiled distance; the others (python-fcl's)
        # are always kept
        closed = [p for p in candidates if measured(p)]
        verdicts = dict(zip(map(id, closed), _sampled(robot, closed, min_distance), strict=True))
        for p in candidates:
            drop, floor = verdicts.get(id(p), (False, None))
            if frozenset((p.a.name, p.b.name)) in included:
                pairs.append(p)
            elif not drop:
                pairs.append(p if floor is None else Pair(p.a, p.b, floor))
        listed = {frozenset((p.a.name, p.b.name)) for p in pairs}
        by_name = {g.name: g for g in geometry}
        pairs += [
            Pair(by_name[x], by_name[y])
            for x, y in map(sorted, included)
            if frozenset((x, y)) not in listed and x in by_name and y in by_name
        ]
    return [p for p in pairs if frozenset((p.a.name, p.b.name)) not in excluded]


def _name_pairs(pairs: Iterable[tuple[str, str]], names: set[str], what: str) -> set[frozenset[str]]:
    result = set()
    for pair in pairs:
        if len(pair) != 2 or not set(pair) <= names:
            raise InvalidInputError(f"{what} pair {pair!r} must name two shapes among {sorted(names)}")
        result.add(frozenset(pair))
    return result


def _neighbours(robot: Any, geometry: Sequence[LinkGeometry]) -> set[frozenset[str]]:
    """Frames with shapes that are consecutive along the chain (no shaped frame between)."""
    chain = robot.symbolic
    shaped = sorted({g.frame for g in geometry}, key=lambda f: robot.frame_names.index(f))
    result = {frozenset(pair) for pair in itertools.pairwise(shaped)}
    # frames moved by the same joints are one body
    for i, a in enumerate(shaped):
        for b in shaped[i + 1 :]:
            if chain.joints_before(a) == chain.joints_before(b):
                result.add(frozenset((a, b)))
    return result


_SAMPLED: weakref.WeakKeyDictionary[Any, dict[Any, list[tuple[bool, float | None]]]] = (
    weakref.WeakKeyDictionary()
)


def _sampled(robot: Any, candidates: list[Pair], min_distance: float) -> list[tuple[bool, float | None]]:
    """For each candidate pair, what sampling says: whether to leave it out (it touches in
    some sample while closer than ``min_distance`` in nearly all, or it never comes close),
    and the floor of a pair kept though always closer than ``min_distance`` (its least
    sampled distance), or None."""
    if not candidates:
        return []
    key = (tuple((p.a.name, p.b.name, id(p.a), id(p.b)) for p in candidates), float(min_distance))
    cache = _SAMPLED.setdefault(robot, {})
    if key not in cache:
        table = _table_function(robot.symbolic, candidates, ())
        values = ca.Function("self_distances", [table.mx_in(0)], [table.call([table.mx_in(0)])[0][:, 0]])
        lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
        hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
        samples = np.random.default_rng(0).uniform(lo, hi, (SAMPLES, robot.n))
        d = np.array(values.map(SAMPLES)(samples.T))
        always = np.mean(d < min_distance, axis=1) >= ALWAYS_TOUCHING
        least = d.min(axis=1)
        cache[key] = [
            (bool(near and low <= 0.0) or bool(low > NEVER_CLOSE), float(low) if near and low > 0.0 else None)
            for near, low in zip(always, least, strict=True)
        ]
    return cache[key]


def measured(pair: Pair) -> bool:
    """Whether the pair's distance is a closed form or compiled C (signed, differentiable
    along q through its witness points), not python-fcl's."""
    return closed_form(pair) or compiles(pair.a.shape, pair.b.shape)


def _contact(
    chain: Any, a: LinkGeometry, b: LinkGeometry | Obstacle, obstacle_pose: ca.SX | None = None
) -> Contact:
    return contact(a.shape, pose(chain, a), b.shape, pose(chain, b, obstacle_pose))


def _table_function(chain: Any, pairs: Sequence[Pair], obstacles: Sequence[Obstacle]) -> ca.Function:
    """``(q, *obstacle poses (16, row-major))`` → one row (distance, point_a, point_b, normal)
    per pair, each pair :func:`measured`: closed forms as SX, compiled convex distances
    through their C functions on the SX poses."""
    poses = [ca.SX.sym(f"pose{k}", 16) for k in range(len(obstacles))]
    of = {id(o): p for o, p in zip(obstacles, poses, strict=True)}
    closed_rows, placed_poses = [], []
    for p in pairs:
        if closed_form(p):
            c = _contact(chain, p.a, p.b, of.get(id(p.b)))
            closed_rows.append(ca.vertcat(c.distance, c.point_a, c.point_b, c.normal).T)
        else:
            placed_poses += [pose(chain, p.a), pose(chain, p.b, of.get(id(p.b)))]
    closed_table = ca.vertcat(*closed_rows) if closed_rows else ca.SX(0, 10)
    terms = ca.Function("pair_terms", [chain.q, *poses], [closed_table, *placed_poses])
    inputs = [ca.MX.sym("q", chain.q.numel()), *(ca.MX.sym(f"pose{k}", 16) for k in range(len(poses)))]
    closed_out, *placed_out = terms.call(inputs)
    rows, next_closed = [], 0
    for p in pairs:
        if closed_form(p):
            rows.append(closed_out[next_closed, :])
            next_closed += 1
            continue
        function = contact_function(p.a.shape, p.b.shape)
        assert function is not None  # measured(p)
        T_a, T_b, *placed_out = placed_out
        found = function.call([ca.DM(shape_data(p.a.shape)), T_a, ca.DM(shape_data(p.b.shape)), T_b])
        rows.append(ca.vertcat(*found).T)
    return ca.Function("pair_distances", inputs, [ca.vertcat(*rows) if rows else ca.MX(0, 10)])


class PairDistances:
    """The signed distances of the :func:`collision_pairs` of ``robot`` at a configuration:
    ``self(q)`` → one :class:`PairDistance` per pair; :meth:`values` → just the distances.
    Obstacles are read at their current pose.

    Args:
        robot: the robot, with its collision geometry.
        obstacles: the obstacles.
        self_collision: also the robot's shapes against each other.
        min_distance: m, as for :func:`collision_pairs`.
        exclude, include: pairs of shape names, as for :func:`collision_pairs`.

    Raises:
        InvalidInputError: as :func:`collision_pairs`.
    """

    def __init__(
        self,
        robot: Any,
        obstacles: Iterable[Obstacle] = (),
        self_collision: bool = True,
        min_distance: float = 0.0,
        exclude: Iterable[tuple[str, str]] = (),
        include: Iterable[tuple[str, str]] = (),
    ) -> None:
        self.robot = robot
        self.obstacles = tuple(obstacles)
        self.pairs = collision_pairs(robot, self.obstacles, self_collision, min_distance, exclude, include)
        self._closed = np.array([measured(p) for p in self.pairs], dtype=bool)
        chosen = [p for p in self.pairs if measured(p)]
        self._function = _table_function(robot.symbolic, chosen, self.obstacles)

    def _table(self, q: Any) -> np.ndarray:
        q = joint_vector(q, self.robot.n)
        table = np.zeros((len(self.pairs), 10))
        table[self._closed] = np.array(self._function(q, *(o.pose.reshape(-1) for o in self.obstacles)))
        for k in np.flatnonzero(~self._closed):  # non-convex meshes, or no compiler: python-fcl (unsigned)
            pair = self.pairs[k]
            T_a, T_b = placed(self.robot, pair.a, q), placed(self.robot, pair.b, q)
            d, p_a, p_b = mesh_distance(pair.a.shape, T_a, pair.b.shape, T_b)
            gap = np.linalg.norm(p_b - p_a)
            table[k] = [d, *p_a, *p_b, *((p_b - p_a) / gap if gap > 1e-12 else np.zeros(3))]
        return table

    def values(self, q: Any) -> np.ndarray:
        """The signed distance of every pair, in :attr:`pairs` order.

        Args:
            q: joint positions, shape ``(n,)`` (rad or m).

        Returns:
            numpy.ndarray: shape ``(len(pairs),)``, m.
        """
        return self._table(q)[:, 0]

    def __call__(self, q: Any) -> list[PairDistance]:
        return [
            PairDistance(float(row[0]), row[1:4], row[4:7], row[7:10], p.a.name, p.b.name)
            for p, row in zip(self.pairs, self._table(q), strict=True)
        ]


def distances(
    robot: Any, q: Any, obstacles: Iterable[Obstacle] = (), self_collision: bool = True
) -> list[PairDistance]:
    """One record per watched pair (see :func:`collision_pairs`): names, signed distance
    (negative in penetration), witness points (world) and the unit normal from a to b;
    convex meshes, cylinders and two boxes through the compiled convex distances
    (:mod:`qpik.collision.convex`), and only non-convex meshes (or every such pair where
    nothing compiles) from python-fcl, whose distance is unsigned (0 in contact).

    The :class:`PairDistances` behind it is kept per robot, for the same obstacles and
    geometry, so that a loop of calls builds it once.

    Args:
        robot: the robot, with its collision geometry.
        q: joint positions, shape ``(n,)`` (rad or m).
        obstacles: the obstacles, at their current poses.
        self_collision: also the robot's shapes against each other.

    Returns:
        list[PairDistance]: one per watched pair (m).

    Raises:
        InvalidInputError: as :func:`collision_pairs`, or a bad ``q``.
    """
    obstacles = tuple(obstacles)
    geometry = (tuple(map(id, robot.geometry)), robot.disabled_collisions)
    key = (tuple(map(id, obstacles)), bool(self_collision), geometry)
    with _DISTANCES_LOCK:
        monitors = _DISTANCES.setdefault(robot, {})
        monitor = monitors.get(key)
    if monitor is None:
        monitor = PairDistances(robot, obstacles, self_collision)  # (it holds the obstacles)
        with _DISTANCES_LOCK:
            if len(monitors) >= 8:  # a few sets of obstacles at a time
                monitors.pop(next(iter(monitors)))
            monitors[key] = monitor
    return monitor(q)


_DISTANCES: weakref.WeakKeyDictionary[Any, dict[Any, PairDistances]] = weakref.WeakKeyDictionary()
_DISTANCES_LOCK = threading.Lock()
