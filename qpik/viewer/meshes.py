"""Triangle meshes of the collision shapes, for drawing: (vertices m×3, faces k×3), in the
shape's own frame (a capsule's and a cylinder's axis along z, centred)."""

from __future__ import annotations

import numpy as np

from qpik.collision.mesh import Mesh
from qpik.collision.shapes import Box, Capsule, Cylinder, HalfSpace, Shape, Sphere

Triangles = tuple[np.ndarray, np.ndarray]
_AROUND, _UP = 24, 8  # segments around the axis, and per quarter of a sphere's meridian


def triangles(shape: Shape) -> Triangles:
    """The surface of ``shape`` as triangles; a half-space is drawn as a 2 m square of its
    boundary plane."""
    if isinstance(shape, Sphere):
        return _rounded(shape.radius, 0.0)
    if isinstance(shape, Capsule):
        return _rounded(shape.radius, shape.length)
    if isinstance(shape, Cylinder):
        return _cylinder(shape.radius, shape.length)
    if isinstance(shape, Box):
        return _box(np.asarray(shape.size, dtype=float))
    if isinstance(shape, HalfSpace):
        corners = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
        return corners, np.array([[0, 1, 2], [0, 2, 3]])
    if isinstance(shape, Mesh):
        return np.asarray(shape.vertices, dtype=float), np.asarray(shape.faces, dtype=np.int64)
    raise TypeError(f"no triangles for {shape!r}")


def _rounded(radius: float, length: float) -> Triangles:
    """A sphere (length 0) or a capsule: latitude rings, the upper hemisphere lifted by
    length/2 and the lower one lowered, so that the rings between them make the side."""
    latitudes = np.linspace(-np.pi / 2, np.pi / 2, 2 * _UP + 1)
    around = np.linspace(0.0, 2 * np.pi, _AROUND, endpoint=False)
    rings = []
    for k, phi in enumerate(latitudes):
        ring = np.column_stack((radius * np.cos(phi) * np.cos(around), radius * np.cos(phi) * np.sin(around)))
        lifts = (
            [-0.5 * length]
            if k < _UP
            else [0.5 * length]
            if k > _UP
            else sorted({-0.5 * length, 0.5 * length})
        )
        for lift in lifts:  # the equator twice for a capsule: the ends of its side
            rings.append(np.column_stack((ring, np.full(_AROUND, radius * np.sin(phi) + lift))))
    return _bands(np.vstack(rings), len(rings))


def _cylinder(radius: float, length: float) -> Triangles:
    around = np.linspace(0.0, 2 * np.pi, _AROUND, endpoint=False)
    circle = np.column_stack((radius * np.cos(around), radius * np.sin(around)))
    bottom = np.column_stack((circle, np.full(_AROUND, -0.5 * length)))
    top = bottom + np.array([0.0, 0.0, length])
    vertices, faces = _bands(np.vstack((bottom, top)), 2)
    centres = np.array([[0.0, 0.0, -0.5 * length], [0.0, 0.0, 0.5 * length]])
    c0, c1 = len(vertices), len(vertices) + 1
    caps = [[c0, (i + 1) % _AROUND, i] for i in range(_AROUND)]
    caps += [[c1, _AROUND + i, _AROUND + (i + 1) % _AROUND] for i in range(_AROUND)]
    return np.vstack((vertices, centres)), np.vstack((faces, caps))


def _bands(vertices: np.ndarray, count: int) -> Triangles:
    """Faces joining ``count`` consecutive rings of ``_AROUND`` vertices each."""
    faces = []
    for r in range(count - 1):
        for i in range(_AROUND):
            a, b = r * _AROUND + i, r * _AROUND + (i + 1) % _AROUND
            faces += [[a, b, b + _AROUND], [a, b + _AROUND, a + _AROUND]]
    return vertices, np.array(faces, dtype=np.int64)


def _box(size: np.ndarray) -> Triangles:
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]) * size
    faces = [
        [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5],  # x = -, +
        [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],  # y = -, +
        [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3],  # z = -, +
    ]  # fmt: skip
    return corners, np.array(faces, dtype=np.int64)
