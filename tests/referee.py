"""An independent referee for collision distances: coal's signed distances on qpik's shapes.

Tests judge qpik's collision rows with it, never with qpik's own distance code.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

import qpik
from qpik.collision import Box, Capsule, Cylinder, HalfSpace, Obstacle, Sphere
from qpik.collision.mesh import Mesh
from qpik.collision.pairs import Pair
from qpik.collision.shapes import Shape

coal: Any
try:
    import coal
except ImportError:  # the tests that need it skip
    coal = None

_GEOMETRY: dict[int, Any] = {}


def coal_shape(shape: Shape) -> Any:
    """coal's geometry of a qpik shape (a mesh as the convex hull qpik uses), made once."""
    if id(shape) in _GEOMETRY:
        return _GEOMETRY[id(shape)][1]
    if isinstance(shape, Mesh):
        vertices, triangles = coal.StdVec_Vec3s(), coal.StdVec_Triangle()
        for v in shape.vertices:
            vertices.append(v)
        for f in shape.faces:
            triangles.append(coal.Triangle(*map(int, f)))
        geometry = coal.Convex(vertices, triangles)
    elif isinstance(shape, Sphere):
        geometry = coal.Sphere(shape.radius)
    elif isinstance(shape, Capsule):
        geometry = coal.Capsule(shape.radius, shape.length)
    elif isinstance(shape, Cylinder):
        geometry = coal.Cylinder(shape.radius, shape.length)
    elif isinstance(shape, Box):
        geometry = coal.Box(*shape.size)
    else:
        assert isinstance(shape, HalfSpace)
        geometry = coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)
    _GEOMETRY[id(shape)] = (shape, geometry)  # the shape kept alive with its id
    return geometry


def coal_distance(a: Shape, T_a: np.ndarray, b: Shape, T_b: np.ndarray, tolerance: float = 1e-10) -> float:
    """coal's signed distance (m) of two shapes at world poses T_a, T_b."""
    request = coal.DistanceRequest()
    request.gjk_tolerance = tolerance
    request.enable_signed_distance = True
    result = coal.DistanceResult()
    pose_a = coal.Transform3s(T_a[:3, :3], T_a[:3, 3])
    pose_b = coal.Transform3s(T_b[:3, :3], T_b[:3, 3])
    coal.distance(coal_shape(a), pose_a, coal_shape(b), pose_b, request, result)
    return float(result.min_distance)


def pair_distances(robot: qpik.Robot, pairs: Sequence[Pair], q: np.ndarray) -> np.ndarray:
    """coal's distance of every pair at q (obstacles where they are now)."""
    frames = {
        f: robot.fk(q, f)
        for f in {p.a.frame for p in pairs} | {getattr(p.b, "frame", "") for p in pairs}
        if f
    }
    values = []
    for p in pairs:
        T_a = frames[p.a.frame] @ p.a.offset
        T_b = p.b.pose if isinstance(p.b, Obstacle) else frames[p.b.frame] @ p.b.offset
        values.append(coal_distance(p.a.shape, T_a, p.b.shape, T_b))
    return np.array(values)


def least_allowed(pairs: Sequence[Pair], min_distance: float) -> np.ndarray:
    """Each pair's own minimum distance: min_distance, or its floor where it has one."""
    return np.array([min_distance if p.floor is None else min(min_distance, p.floor) for p in pairs])
