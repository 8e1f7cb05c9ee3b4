"""Collision geometry: primitive shapes, obstacles, and closed-form signed distances."""

from qpik.collision.distance import Contact, Distance, closest_segment_points, contact, distance
from qpik.collision.obstacle import Obstacle
from qpik.collision.shapes import Box, Capsule, Cylinder, HalfSpace, Shape, Sphere

__all__ = [
    "Box",
    "Capsule",
    "Contact",
    "Cylinder",
    "Distance",
    "HalfSpace",
    "Obstacle",
    "Shape",
    "Sphere",
    "closest_segment_points",
    "contact",
    "distance",
]
