r"""Triangle meshes as collision shapes, with distances from python-fcl.

A :class:`Mesh` is its vertices and triangles in its own frame. By default it stands for
its convex hull (``scipy.spatial.ConvexHull``): fcl's GJK on a convex polytope is fast
and its distance is what a collision margin wants; ``convex=False`` keeps the
triangles as an fcl bounding-volume hierarchy (exact, slower). Files (STL, OBJ, DAE,
…) load through trimesh (COLLADA through pycollada), the optional ``mesh`` extra.

Mesh distances are numeric, not symbolic: :func:`mesh_distance` asks fcl (in its
unsigned mode, whose witness points are reliable; two shapes in contact have distance
0) and the collision constraint builds those pairs' rows from the witness points and
the compiled Jacobians at every step.

python-fcl (0.7) reports a BVH's witness points in its own conventions, measured
against coal in ``tests/test_fcl_mesh.py``: with a primitive *first* and a BVH second
it returns the BVH's point first (the points swapped); a BVH against a sphere gives
each point in its own object's frame (fcl's sphere–triangle routine), every other pair
in the world frame. :func:`mesh_distance` therefore always asks with the BVH first and
maps a sphere pair's points to the world. fcl has no half-space distance (python-fcl
crashes the process on one): a half-space pair is the lowest point of the other shape
along the normal (a mesh's lowest vertex; exact for triangles).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import fcl
import numpy as np

from qpik._checks import finite_array
from qpik.collision.shapes import Box, Capsule, Cylinder, HalfSpace, Shape, Sphere
from qpik.exceptions import InvalidInputError


@dataclass(frozen=True, eq=False, repr=False)
class Mesh(Shape):
    """A triangle mesh, used as its convex hull unless ``convex=False``.

    Args:
        vertices: shape ``(v, 3)`` with v ≥ 4, m, in the shape's own frame.
        faces: shape ``(k, 3)``, integer vertex indices.
        convex: keep the convex hull only (distances by compiled GJK); ``False`` keeps the
            triangles (distances by python-fcl).
        source: where the mesh came from, for messages.

    Raises:
        InvalidInputError: wrong shapes, indices out of range, or no convex hull (a flat mesh).
    """

    vertices: np.ndarray
    faces: np.ndarray
    convex: bool = True
    source: str = ""
    _geometry: Any = field(default=None, compare=False)

    def __init__(self, vertices: Any, faces: Any, convex: bool = True, source: str = "") -> None:
        points = finite_array(vertices, "vertices")
        if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 4:
            raise InvalidInputError(f"mesh vertices must be m × 3 with m >= 4, got shape {points.shape}")
        triangles = np.asarray(faces)
        if triangles.ndim != 2 or triangles.shape[1] != 3 or not np.issubdtype(triangles.dtype, np.integer):
            raise InvalidInputError(f"mesh faces must be k × 3 vertex indices, got shape {triangles.shape}")
        if triangles.size and (triangles.min() < 0 or triangles.max() >= points.shape[0]):
            raise InvalidInputError("mesh faces index vertices that do not exist")
        if convex:
            from scipy.spatial import ConvexHull, QhullError

            try:
                hull = ConvexHull(points)
            except QhullError as exc:
                raise InvalidInputError(f"mesh {source or ''} has no convex hull (flat?): {exc}") from None
            used = np.unique(hull.simplices)
            remap = np.full(points.shape[0], -1)
            remap[used] = np.arange(used.size)
            points, triangles = points[used], remap[hull.simplices]
        object.__setattr__(self, "vertices", points)
        object.__setattr__(self, "faces", triangles.astype(np.int64))
        object.__setattr__(self, "convex", bool(convex))
        object.__setattr__(self, "source", source)
        object.__setattr__(self, "_geometry", None)

    @classmethod
    def load(cls, path: str | Path, scale: Any = 1.0, convex: bool = True) -> Mesh:
        """A mesh from a file, its vertices scaled by ``scale`` (one value or three): every
        format trimesh reads (STL, OBJ, PLY, ...; COLLADA ``.dae`` through pycollada, both in
        the ``mesh`` extra), a file of several parts as one mesh (each part placed by the
        file's own transforms).

        Args:
            path: the mesh file.
            scale: the factor from the file's units to m, one value or shape ``(3,)``.
            convex: as for :class:`Mesh`.

        Returns:
            Mesh: the mesh.

        Raises:
            InvalidInputError: naming the file when it is missing, a reader is not installed,
                or it holds no usable triangles.
        """
        location = Path(path)
        if not location.is_file():
            raise InvalidInputError(f"mesh file not found: {location}")
        try:
            import trimesh
        except ImportError:
            raise InvalidInputError(f"reading {location} needs trimesh: pip install 'qpik[mesh]'") from None
        try:
            loaded = trimesh.load_mesh(str(location))
        except ImportError as exc:  # a format's optional reader (pycollada), imported when first used
            raise InvalidInputError(
                f"reading {location} needs a mesh reader that is not installed ({exc}): "
                "pip install 'qpik[mesh]'"
            ) from None
        except Exception as exc:  # trimesh and its readers raise many kinds
            raise InvalidInputError(f"mesh file {location} could not be read: {exc}") from None
        factor = np.broadcast_to(np.asarray(scale, dtype=float), (3,))
        vertices = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=float)
        faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3), dtype=np.int64)))
        try:
            return cls(vertices * factor, faces, convex, str(location))
        except InvalidInputError as exc:
            raise InvalidInputError(f"mesh file {location} holds no usable mesh: {exc}") from None

    @property
    def radius(self) -> float:
        """Radius of the ball about the mesh's origin that holds it, m."""
        return float(np.max(np.linalg.norm(self.vertices, axis=1)))

    def fcl_geometry(self) -> fcl.CollisionGeometry:
        """The fcl geometry (made once): a convex polytope, or a BVH of the triangles."""
        if self._geometry is None:
            if self.convex:
                flat = np.column_stack((np.full(len(self.faces), 3), self.faces)).ravel()
                geometry = fcl.Convex(self.vertices, len(self.faces), flat)
            else:
                geometry = fcl.BVHModel()
                geometry.beginModel(len(self.vertices), len(self.faces))
                geometry.addSubModel(self.vertices, self.faces)
                geometry.endModel()
            object.__setattr__(self, "_geometry", geometry)
        return self._geometry

    def __repr__(self) -> str:
        kind = "convex hull" if self.convex else "triangles"
        where = f", {self.source!r}" if self.source else ""
        return f"Mesh({len(self.vertices)} vertices, {len(self.faces)} faces, {kind}{where})"


def fcl_shape(shape: Shape) -> fcl.CollisionGeometry:
    """The python-fcl geometry of any qpik shape."""
    if isinstance(shape, Mesh):
        return shape.fcl_geometry()
    if isinstance(shape, Sphere):
        return fcl.Sphere(shape.radius)
    if isinstance(shape, Capsule):
        return fcl.Capsule(shape.radius, shape.length)
    if isinstance(shape, Cylinder):
        return fcl.Cylinder(shape.radius, shape.length)
    if isinstance(shape, Box):
        return fcl.Box(*shape.size)
    if isinstance(shape, HalfSpace):
        return fcl.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)
    raise InvalidInputError(f"no fcl geometry for {shape!r}")


def _bvh(shape: Shape) -> bool:
    """Whether fcl holds the shape as a bounding-volume hierarchy of triangles."""
    return isinstance(shape, Mesh) and not shape.convex


def _world(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return T[:3, :3] @ p + T[:3, 3]


def _fcl_distance(
    shape_a: Shape, T_a: np.ndarray, shape_b: Shape, T_b: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """fcl's distance and world witness points, a BVH (if any) passed first (see the module)."""
    objects = [
        fcl.CollisionObject(fcl_shape(s), fcl.Transform(T[:3, :3], T[:3, 3]))
        for s, T in ((shape_a, T_a), (shape_b, T_b))
    ]
    result = fcl.DistanceResult()
    d = fcl.distance(*objects, fcl.DistanceRequest(enable_nearest_points=True), result)
    p_a, p_b = np.array(result.nearest_points[0]), np.array(result.nearest_points[1])
    if _bvh(shape_a) and isinstance(shape_b, Sphere):  # each point in its own object's frame
        p_a, p_b = _world(T_a, p_a), _world(T_b, p_b)
    return max(float(d), 0.0), p_a, p_b


def _lowest_point(shape: Shape, T: np.ndarray, n: np.ndarray) -> np.ndarray:
    r"""The point of a shape (at world pose T) least along the unit direction n (its
    support point along −n), world frame: a mesh's lowest vertex, a box's lowest corner,
    a round shape's segment end less its radius, a cylinder's rim point."""
    R, c = T[:3, :3], T[:3, 3]
    down = -(R.T @ n)  # -n in the shape's frame
    if isinstance(shape, Mesh):
        return _world(T, shape.vertices[np.argmin(shape.vertices @ -down)])
    if isinstance(shape, Box):
        return _world(T, np.where(down >= 0.0, 1.0, -1.0) * shape.half)
    if isinstance(shape, Sphere):
        return c + shape.radius * -n
    if isinstance(shape, (Capsule, Cylinder)):
        end = np.array([0.0, 0.0, 0.5 * shape.length * (1.0 if down[2] >= 0.0 else -1.0)])
        if isinstance(shape, Capsule):
            return _world(T, end) + shape.radius * -n
        radial = np.array([down[0], down[1], 0.0])
        norm = np.linalg.norm(radial)
        return _world(T, end + (shape.radius * radial / norm if norm > 1e-12 else 0.0))
    raise InvalidInputError(f"no distance between a half-space and {shape!r}")


def _half_space_distance(
    T_h: np.ndarray, shape: Shape, T: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    r"""Unsigned distance from a half-space (boundary through :math:`o`, outward unit
    normal :math:`n`) to a shape: :math:`d = \max(0, n^\top (p - o))` at the shape's lowest
    point p; witness points :math:`p - n\,n^\top(p - o)` on the half-space's boundary, and p."""
    n, origin = T_h[:3, 2], T_h[:3, 3]
    p = _lowest_point(shape, T, n)
    height = float(n @ (p - origin))
    return max(height, 0.0), p - height * n, p


def mesh_distance(
    shape_a: Shape, T_a: np.ndarray, shape_b: Shape, T_b: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """The unsigned distance of two shapes at world poses T_a, T_b (0 in contact) and the
    witness point on each, world frame (fcl's, in the module's conventions).

    Raises:
        InvalidInputError: two half-spaces, or a half-space and a shape without a lowest point.
    """
    if isinstance(shape_a, HalfSpace) or isinstance(shape_b, HalfSpace):
        if isinstance(shape_a, HalfSpace) and isinstance(shape_b, HalfSpace):
            raise InvalidInputError("no distance between two half-spaces")
        if isinstance(shape_a, HalfSpace):
            return _half_space_distance(T_a, shape_b, T_b)
        d, p_b, p_a = _half_space_distance(T_b, shape_a, T_a)
        return d, p_a, p_b
    if _bvh(shape_b) and not _bvh(shape_a):
        d, p_b, p_a = _fcl_distance(shape_b, T_b, shape_a, T_a)
        return d, p_a, p_b
    return _fcl_distance(shape_a, T_a, shape_b, T_b)
