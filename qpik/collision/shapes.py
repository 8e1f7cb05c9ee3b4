"""Collision shapes: primitives in their own frame, sizes in metres.

Each shape is described in a local frame: a :class:`Sphere` is centred at its
origin, a :class:`Capsule` and a :class:`Cylinder` have their axis along local z and
are centred, a :class:`Box` is centred with edges along the axes, and a
:class:`HalfSpace` is the solid ``z <= 0`` of its frame (its boundary plane is the
frame's x–y plane, its outward normal local +z). Where a shape sits is given by a
pose (4×4) elsewhere: a link's geometry offset or an :class:`~qpik.collision.Obstacle`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from qpik._checks import finite_array, positive
from qpik.exceptions import InvalidInputError


class Shape:
    """Base class of the collision shapes."""

    def with_dimensions(self, **values: Any) -> Shape:
        """A copy with other dimension values, unchecked: symbols (CasADi SX), so that one
        distance function serves every shape of this kind.

        Args:
            **values: dimension name → value (``radius=``, ``length=``, ``size=``).

        Returns:
            Shape: a shape of the same kind.
        """
        copy = object.__new__(type(self))
        for name in self.__dataclass_fields__:  # type: ignore[attr-defined]
            object.__setattr__(copy, name, values.get(name, getattr(self, name)))
        return copy


@dataclass(frozen=True, init=False)
class Sphere(Shape):
    """A ball around the frame's origin.

    Args:
        radius: > 0, m.

    Raises:
        InvalidInputError: a radius that is not positive and finite.
    """

    radius: float

    def __init__(self, radius: float) -> None:
        object.__setattr__(self, "radius", positive(radius, "radius"))


@dataclass(frozen=True, init=False)
class _Rod(Shape):
    """A shape of a ``radius`` around the local z axis over a ``length`` (m), centred."""

    radius: float
    length: float

    def __init__(self, radius: float, length: float) -> None:
        object.__setattr__(self, "radius", positive(radius, "radius"))
        object.__setattr__(self, "length", positive(length, "length"))


@dataclass(frozen=True, init=False)
class Capsule(_Rod):
    """The points within ``radius`` of the segment from z = -length/2 to z = +length/2
    (``length`` is the segment's, the capsule is ``length + 2 radius`` long).

    Args:
        radius: > 0, m.
        length: > 0, m, the length of the axis segment.

    Raises:
        InvalidInputError: a dimension that is not positive and finite.
    """


@dataclass(frozen=True, init=False)
class Cylinder(_Rod):
    """A solid cylinder around local z, from z = -length/2 to +length/2.

    Args:
        radius: > 0, m.
        length: > 0, m.

    Raises:
        InvalidInputError: a dimension that is not positive and finite.
    """


@dataclass(frozen=True, init=False)
class Box(Shape):
    """A box centred on the frame's origin, edges along its axes.

    Args:
        size: the edge lengths (x, y, z), shape ``(3,)``, each > 0, m.

    Raises:
        InvalidInputError: not three positive finite lengths.
    """

    size: tuple[float, float, float]

    def __init__(self, size: Any) -> None:
        edges = finite_array(size, "size", (3,))
        if np.any(edges <= 0):
            raise InvalidInputError(f"size must be three edge lengths > 0, got {edges.tolist()}")
        object.__setattr__(self, "size", tuple(float(v) for v in edges))

    @property
    def half(self) -> np.ndarray:
        """Half the edge lengths, shape ``(3,)``, m."""
        return 0.5 * np.asarray(self.size)


@dataclass(frozen=True)
class HalfSpace(Shape):
    """The solid ``z <= 0`` of its frame: a floor, a wall or a table top (boundary plane
    x–y, outward normal +z)."""
