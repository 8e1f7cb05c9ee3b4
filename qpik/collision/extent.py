"""How far a shape reaches from its own origin."""

from __future__ import annotations

import numpy as np

from qpik.collision.mesh import Mesh
from qpik.collision.shapes import Box, Capsule, Cylinder, HalfSpace, Shape, Sphere


def bounding_radius(shape: Shape) -> float:
    """Radius of a ball around the shape's origin that holds it (inf for a half-space)."""
    if isinstance(shape, Sphere):
        return shape.radius
    if isinstance(shape, Capsule):
        return shape.radius + 0.5 * shape.length
    if isinstance(shape, Box):
        return float(np.linalg.norm(shape.half))
    if isinstance(shape, HalfSpace):
        return np.inf
    if isinstance(shape, Cylinder):
        return float(np.hypot(shape.radius, 0.5 * shape.length))
    if isinstance(shape, Mesh):
        return shape.radius
    raise TypeError(f"no bounding ball for {shape!r}")
