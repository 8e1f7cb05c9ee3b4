"""Collision geometry: primitive shapes, obstacles, and closed-form signed distances."""

from qpik.collision.distance import Contact, Distance, closest_segment_points, contact, distance, pieces
from qpik.collision.geometry import LinkGeometry, capsule_between, capsules_between_origins
from qpik.collision.mesh import Mesh
from qpik.collision.obstacle import Obstacle
from qpik.collision.pairs import Pair, PairDistance, PairDistances, collision_pairs, distances
from qpik.collision.shapes import Box, Capsule, Cylinder, HalfSpace, Shape, Sphere

__all__ = [
    "Box",
    "Capsule",
    "Contact",
    "Cylinder",
    "Distance",
    "HalfSpace",
    "LinkGeometry",
    "Mesh",
    "Obstacle",
    "Pair",
    "PairDistance",
    "PairDistances",
    "Shape",
    "Sphere",
    "capsule_between",
    "capsules_between_origins",
    "closest_segment_points",
    "collision_pairs",
    "contact",
    "distance",
    "distances",
    "pieces",
]
