r"""Collision rows of the pairs that nothing compiled measures, from python-fcl's witness points.

A non-convex mesh (python-fcl's BVH of its triangles), and where no C compiler is found
a convex mesh, a cylinder or two boxes, has no distance inside the compiled problem:
this is the only place collision rows are written in numpy. Each step, python-fcl
measures the distance and witness points of each piece of such a pair
(:func:`~qpik.collision.distance.pieces`' order: the closest points, then each capsule
end against the other shape), and the rows then come from the compiled rows' own
definition, :func:`~qpik.collision.screening.rows_from_contacts` (the same piece rows,
repeated-piece test and second-order correction, compiled once for numbers). What is
left here is what python-fcl needs: the poses and Jacobians in numpy, a bounding-ball
screen, a normal where the witness points coincide (the last one is kept), and the
pieces measured again where the last command leads within
:data:`~qpik.collision.screening.CONTACT_BAND` of contact.

As for the compiled rows, with acceleration limits every pair's influence distance grows
by the braking room of :func:`~qpik.collision.braking.room_function` (the robot's own
pairs by the arm's, a moving obstacle's pairs also by its travel while the arm reacts).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from qpik.collision.braking import NO_RATES, JointRates, room_function
from qpik.collision.extent import bounding_radius
from qpik.collision.geometry import LinkGeometry
from qpik.collision.mesh import mesh_distance
from qpik.collision.obstacle import Obstacle
from qpik.collision.pairs import Pair, placed
from qpik.collision.screening import RateLaw, in_contact_band, obstacle_ahead, rows_from_contacts
from qpik.collision.shapes import Capsule, Sphere
from qpik.compiled import CompiledFunction

Piece = tuple[str, float]  # ("", 0) the closest points; ("a" or "b", ±1) a capsule end
_COINCIDENT = 1e-6  # m: witness points this close give no direction (the last normal is kept)


def pieces_of(pair: Pair) -> list[Piece]:
    """The pieces of a pair for python-fcl, in :func:`~qpik.collision.distance.piece_names`
    order."""
    pieces: list[Piece] = [("", 0.0)]
    for side, shape in (("a", pair.a.shape), ("b", pair.b.shape)):
        if isinstance(shape, Capsule):
            pieces += [(side, -1.0), (side, 1.0)]
    return pieces


def measure(
    pair: Pair, piece: Piece, T_a: np.ndarray, T_b: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """python-fcl's distance and witness points of one piece at poses T_a, T_b."""
    side, sign = piece
    a, b = pair.a.shape, pair.b.shape
    if side:
        rod = a if side == "a" else b
        assert isinstance(rod, Capsule)
        T = (T_a if side == "a" else T_b).copy()
        T[:3, 3] += sign * 0.5 * rod.length * T[:3, 2]
        if side == "a":
            a, T_a = Sphere(rod.radius), T
        else:
            b, T_b = Sphere(rod.radius), T
    return mesh_distance(a, T_a, b, T_b)


@dataclass
class _Watched:
    """One measured pair: its pieces, its first row, its rows' function (shared by the
    pairs of as many pieces and the same side b) and the normal each piece last had."""

    pair: Pair
    pieces: list[Piece]
    start: int
    rows: CompiledFunction
    normals: np.ndarray


class FclRows:
    """The rows of ``pairs`` measured by python-fcl (see the module): :meth:`fill` is a
    :class:`~qpik.constraints.base.NumericRows` fill. ``values()`` gives the constraint's
    (min distance, influence distance, gain) at the step; ``law`` and ``rates`` (the
    problem's joint limits) are those of the compiled rows
    (:func:`~qpik.collision.screening.rows_function`)."""

    def __init__(
        self,
        robot: Any,
        pairs: Sequence[Pair],
        values: Callable[[], np.ndarray],
        law: RateLaw,
        rates: JointRates = NO_RATES,
    ) -> None:
        self.robot, self.values = robot, values
        shared: dict[tuple[int, bool], CompiledFunction] = {}
        self.watched: list[_Watched] = []
        start = 0
        for pair in pairs:
            pieces, obstacle = pieces_of(pair), isinstance(pair.b, Obstacle)
            key = (len(pieces), obstacle)
            if key not in shared:
                shared[key] = CompiledFunction(rows_from_contacts(robot.n, len(pieces), obstacle, law, rates))
            normals = np.tile([0.0, 0.0, 1.0], (len(pieces), 1))  # kept through contact (d = 0)
            self.watched.append(_Watched(pair, pieces, start, shared[key], normals))
            start += len(pieces)
        self.count = start
        obstacles = list({id(p.b): p.b for p in pairs if isinstance(p.b, Obstacle)}.values())
        self._ahead = obstacle_ahead("fcl_rows", obstacles[:1])  # an obstacle's pose a step ahead
        shapes = list({id(s): s for p in pairs for s in (p.a, p.b) if isinstance(s, LinkGeometry)}.values())
        self._obstacles = obstacles
        self._slot = [1 + obstacles.index(p.b) if isinstance(p.b, Obstacle) else 0 for p in pairs]
        self._room = room_function("fcl_rows", robot, shapes, rates, obstacles) if rates.braking else None

    def fill(
        self, q: np.ndarray, dt: float, qd: np.ndarray, C: np.ndarray, l: np.ndarray, u: np.ndarray
    ) -> bool:
        """Write the rows at ``q`` (the last command ``qd``, a step ``dt``) into ``C``, ``l``,
        ``u``; whether any pair is within the contact band (its rows read ``qd``)."""
        C[...], l[...], u[...] = 0.0, -np.inf, np.inf
        values = self.values()
        rooms = self._rooms(qd, dt)
        touching = False
        for item, slot in zip(self.watched, self._slot, strict=True):
            pair = item.pair
            influence = values[1] + rooms[slot]
            T_a, T_b = placed(self.robot, pair.a, q), placed(self.robot, pair.b, q)
            centres = np.linalg.norm(T_b[:3, 3] - T_a[:3, 3])
            if centres - bounding_radius(pair.a.shape) - bounding_radius(pair.b.shape) >= influence:
                continue
            contacts = [measure(pair, piece, T_a, T_b) for piece in item.pieces]
            distances = np.array([c[0] for c in contacts])
            if distances.min() >= influence:
                continue
            least = values[0] if pair.floor is None else min(values[0], pair.floor)
            contact = bool(in_contact_band(distances.min(), least))
            reached = self._reached(item, q, dt, qd) if contact else np.full(len(contacts), np.inf)
            self._evaluate(item, q, T_b, contacts, np.array([least, influence, values[2]]), dt, qd, reached)
            rows = slice(item.start, item.start + len(item.pieces))
            C[rows], l[rows] = item.rows.outputs["C"], item.rows.outputs["l"][:, 0]
            touching |= contact
        return touching

    def _rooms(self, qd: np.ndarray, dt: float) -> np.ndarray:
        """The braking room (m) of the robot's own pairs, then of each obstacle's pairs."""
        if self._room is None:
            return np.zeros(len(self._obstacles) + 1)
        data = [np.concatenate([o.pose.ravel(), o.twist]) for o in self._obstacles]
        return np.asarray(self._room(qd, dt, *data), dtype=float).ravel()

    def _reached(self, item: _Watched, q: np.ndarray, dt: float, qd: np.ndarray) -> np.ndarray:
        """Each piece's distance where the last command leads, against an obstacle where its
        twist takes it."""
        pair, ahead = item.pair, q + dt * qd
        T_a = placed(self.robot, pair.a, ahead)
        if isinstance(pair.b, Obstacle):
            data = np.concatenate([pair.b.pose.ravel(), pair.b.twist])
            T_b = np.array(self._ahead(data, dt))
        else:
            T_b = placed(self.robot, pair.b, ahead)
        return np.array([measure(pair, piece, T_a, T_b)[0] for piece in item.pieces])

    def _evaluate(
        self,
        item: _Watched,
        q: np.ndarray,
        T_b: np.ndarray,
        contacts: list[tuple[float, np.ndarray, np.ndarray]],
        params: np.ndarray,
        dt: float,
        qd: np.ndarray,
        reached: np.ndarray,
    ) -> None:
        """The pair's rows function evaluated at its measured contacts."""
        points_a, points_b = np.array([c[1] for c in contacts]), np.array([c[2] for c in contacts])
        apart = points_b - points_a
        length = np.linalg.norm(apart, axis=1)
        known = length > _COINCIDENT
        item.normals[known] = apart[known] / length[known, None]
        J_a, o_a = self._frame(item.pair.a, q)
        if isinstance(item.pair.b, Obstacle):
            J_b, o_b, twist = np.zeros((6, self.robot.n)), np.zeros(3), item.pair.b.twist
        else:
            (J_b, o_b), twist = self._frame(item.pair.b, q), np.zeros(6)
        values = (
            np.array([c[0] for c in contacts]),
            points_a,
            points_b,
            item.normals,
            J_a,
            o_a,
            J_b,
            o_b,
            T_b,
            twist,
            params,
            dt,
            qd,
            reached,
        )
        for buffer, value in zip(item.rows.inputs, values, strict=True):
            buffer[...] = np.asarray(value, dtype=float).ravel()
        item.rows()

    def _frame(self, shape: LinkGeometry, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The Jacobian (6 × n) and origin of the shape's frame at ``q``."""
        return self.robot.jacobian(q, shape.frame), self.robot.fk(q, shape.frame)[:3, 3]
