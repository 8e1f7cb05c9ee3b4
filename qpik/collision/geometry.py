"""A robot's collision model: shapes attached to its frames."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from qpik._checks import finite_array, positive, rigid_transform
from qpik.collision.shapes import Capsule, Shape, Sphere
from qpik.exceptions import InvalidInputError


@dataclass(frozen=True, eq=False)
class LinkGeometry:
    """A shape fixed to one of the robot's frames.

    Args:
        name: the shape's name, unique on the robot.
        frame: the robot frame it moves with.
        shape: the shape (:mod:`qpik.collision.shapes`, m).
        offset: its 4×4 pose in ``frame``'s coordinates (m; default identity).

    Raises:
        InvalidInputError: ``shape`` is not a shape, or ``offset`` not a rigid transform.
    """

    name: str
    frame: str
    shape: Shape
    offset: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        if not isinstance(self.shape, Shape):
            raise InvalidInputError(
                f"geometry {self.name!r}: shape must be a qpik.collision shape, got {self.shape!r}"
            )
        offset = rigid_transform(self.offset, f"offset of {self.name!r}").copy()
        offset.setflags(write=False)
        object.__setattr__(self, "offset", offset)

    def __repr__(self) -> str:
        return f"LinkGeometry({self.name!r}, on {self.frame!r}, {self.shape!r})"


def capsule_between(name: str, frame: str, radius: float, start: Any, end: Any) -> LinkGeometry:
    """The capsule around a segment; a sphere when the two points coincide.

    Args:
        name: the shape's name.
        frame: the robot frame it moves with.
        radius: > 0, m.
        start, end: the segment's ends in ``frame``'s coordinates, shape ``(3,)`` each, m.

    Returns:
        LinkGeometry: the capsule (or sphere), centred between the ends, its z axis along
        the segment.

    Raises:
        InvalidInputError: a radius that is not positive, or ends that are not 3 finite values.
    """
    r = positive(radius, f"radius of {name!r}")
    a, b = finite_array(start, "start", (3,)), finite_array(end, "end", (3,))
    axis = b - a
    length = float(np.linalg.norm(axis))
    pose = np.eye(4)
    pose[:3, 3] = 0.5 * (a + b)
    if length < 1e-9:
        return LinkGeometry(name, frame, Sphere(r), pose)
    pose[:3, :3] = _z_along(axis / length)
    return LinkGeometry(name, frame, Capsule(r, length), pose)


def capsules_between_origins(robot: Any, radius: Any, frames: list[str] | None = None) -> list[LinkGeometry]:
    """A capsule model of a serial arm: for each frame (default every frame after the
    first), a capsule of ``radius`` (m; one value, or one per frame) around the segment
    from the previous frame's origin to its own, attached to whichever of the two frames
    it is rigid in (the frame itself with standard DH, where joint i turns about an axis
    through frame i-1's origin; the previous frame with modified DH), checked at two
    random configurations. Consecutive capsules share an end: the chain has no gaps.
    Frames at the same origin as the previous one (a DH wrist) get no shape: the
    neighbouring capsules' rounded ends already cover that joint.

    Args:
        robot: the robot.
        radius: m, one value or one per frame in ``frames``.
        frames: the frames that end a segment (default every frame after the first).

    Returns:
        list[LinkGeometry]: the capsules, to pass to :meth:`qpik.Robot.add_geometry`.

    Raises:
        InvalidInputError: the first frame, an unknown frame, or two origins with no rigid
            segment between them.
    """
    names = list(robot.frame_names)
    frames = names[1:] if frames is None else frames
    radii = np.broadcast_to(np.asarray(radius, dtype=float), (len(frames),))
    rng = np.random.default_rng(0)
    samples = [robot.q_neutral, np.clip(robot.q_neutral + rng.normal(size=robot.n), robot.q_min, robot.q_max)]

    def rigid_origin(of: str, seen_from: str) -> np.ndarray | None:
        """``of``'s origin in ``seen_from``'s coordinates, if it does not move there."""
        points = [np.linalg.solve(robot.fk(q, seen_from), robot.fk(q, of)[:, 3])[:3] for q in samples]
        return points[0] if np.allclose(points[0], points[1], atol=1e-9) else None

    model = []
    for frame, r in zip(frames, radii, strict=True):
        if frame not in names or names.index(frame) == 0:
            raise InvalidInputError(f"capsules need a frame after the first one, got {frame!r}")
        previous = names[names.index(frame) - 1]
        owner, start = frame, rigid_origin(previous, frame)
        if start is None:  # the segment moves with the previous frame instead
            owner, start = previous, rigid_origin(frame, previous)
        if start is None:
            raise InvalidInputError(f"no rigid segment between the origins of {previous!r} and {frame!r}")
        if np.linalg.norm(start) > 1e-9:
            model.append(capsule_between(frame, owner, float(r), start, np.zeros(3)))
    return model


def _z_along(z: np.ndarray) -> np.ndarray:
    """A rotation whose z axis is the unit vector ``z``."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack((x, np.cross(z, x), z))
