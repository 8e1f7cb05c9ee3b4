"""World objects the arm must keep away from."""

from __future__ import annotations

from typing import Any

import numpy as np

from qpik._checks import finite_array, rigid_transform
from qpik.collision.shapes import Shape
from qpik.exceptions import InvalidInputError
from qpik.parameters import Parametrized


class Obstacle(Parametrized):
    """A shape placed in the world at ``pose`` (4×4), optionally moving with ``twist``
    ``[v; ω]`` (world frame, m/s and rad/s, about the pose's origin). The pose and twist
    are parameters: :meth:`set_pose` reaches every compiled problem using the obstacle."""

    def __init__(self, shape: Shape, pose: Any = None, name: str | None = None, twist: Any = None) -> None:
        super().__init__()
        if not isinstance(shape, Shape):
            raise InvalidInputError(f"shape must be a qpik.collision shape, got {shape!r}")
        self.shape = shape
        self.name = name or type(shape).__name__.lower()
        self.parameter("pose", np.eye(4))  # row-major 4×4
        self.parameter("twist", np.zeros(6))
        self.set_pose(np.eye(4) if pose is None else pose, twist)

    @property
    def pose(self) -> np.ndarray:
        return self._view("pose").reshape(4, 4).copy()

    @property
    def twist(self) -> np.ndarray:
        return self._view("twist").copy()

    def set_pose(self, T: Any, twist: Any = None) -> None:
        """Move the obstacle to pose ``T`` (4×4 rigid transform), moving at ``twist`` (6,
        default zero)."""
        self._view("pose")[...] = rigid_transform(T, "pose").reshape(-1)
        self._view("twist")[...] = 0.0 if twist is None else finite_array(twist, "twist", (6,))

    def __repr__(self) -> str:
        return f"Obstacle({self.shape!r}, name={self.name!r})"
