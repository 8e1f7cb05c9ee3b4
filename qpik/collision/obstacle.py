"""World objects the arm must keep away from."""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np

from qpik._checks import finite_array, rigid_transform
from qpik.collision.shapes import Shape
from qpik.exceptions import InvalidInputError
from qpik.parameters import Parametrized
from qpik.spatial import so3_log


class Obstacle(Parametrized):
    """A shape placed in the world at ``pose`` (4×4), optionally moving with ``twist``
    ``[v; ω]`` (world frame, m/s and rad/s, about the pose's origin). The pose and twist
    are parameters: :meth:`set_pose` reaches every compiled problem using the obstacle.

    An obstacle moved by :meth:`set_pose` without a twist gets one estimated from its
    poses: at the first controller step after a move, the displacement since the previous
    move divided by the time that controller stepped between them (:meth:`advance`), so
    that the collision rows see it coming; it falls back to zero once the obstacle has
    not moved for twice that time. Each controller or MPC using the obstacle keeps its own
    clock, so that one obstacle shared by several (two arms beside one ball) gets the same
    estimate as when it has one.

    Args:
        shape: the obstacle's shape (:mod:`qpik.collision.shapes`, m), in its own frame.
        pose: its 4×4 pose in the world (m; default identity).
        name: a name, unique among a constraint's obstacles (default the shape's kind).
        twist: its twist ``[v; ω]``, shape ``(6,)``, world frame, m/s and rad/s, about the
            pose's origin (default zero).

    Raises:
        InvalidInputError: ``shape`` is not a shape, ``pose`` not a rigid transform, or
            ``twist`` not 6 finite values.
    """

    fixed_after_build = ("shape", "name")

    def __init__(self, shape: Shape, pose: Any = None, name: str | None = None, twist: Any = None) -> None:
        super().__init__()
        if not isinstance(shape, Shape):
            raise InvalidInputError(f"shape must be a qpik.collision shape, got {shape!r}")
        self.shape = shape
        self.name = name or type(shape).__name__.lower()
        self.parameter("pose", np.eye(4))  # row-major 4×4
        self.parameter("twist", np.zeros(6))
        self._seen: np.ndarray | None = None  # the pose of the last move an estimate started from
        self._moved_without_twist = False  # since the last step
        self._moves = 0  # moves estimated so far
        # per reader (a controller's or an MPC's step hooks): the move its clock counts from,
        # and the s it stepped since
        self._elapsed: weakref.WeakKeyDictionary[Any, tuple[int, float]] = weakref.WeakKeyDictionary()
        self._interval = np.inf  # s between the last two moves
        self.advancing = False  # a twist being estimated: advance() has work
        self.set_pose(np.eye(4) if pose is None else pose, twist)
        self._seen, self._moved_without_twist, self.advancing = self.pose, False, False

    @property
    def pose(self) -> np.ndarray:
        """The current pose, 4×4 (m)."""
        return self._view("pose").reshape(4, 4).copy()

    @property
    def twist(self) -> np.ndarray:
        """The current twist ``[v; ω]``, shape ``(6,)`` (m/s, rad/s), given or estimated."""
        return self._view("twist").copy()

    def set_pose(self, T: Any, twist: Any = None) -> None:
        """Move the obstacle; it reaches every compiled problem using the obstacle.

        Args:
            T: the new pose, a 4×4 rigid transform in the world (m).
            twist: its twist ``[v; ω]``, shape ``(6,)`` (m/s, rad/s); without one, the next
                controller step estimates it from the motion.

        Raises:
            InvalidInputError: ``T`` is not a rigid transform, or ``twist`` not 6 finite values.
        """
        pose = rigid_transform(T, "pose")
        velocity = None if twist is None else finite_array(twist, "twist", (6,))
        self._view("pose")[...] = pose.reshape(-1)
        if velocity is not None:  # given: no estimate until a move without one
            self._view("twist")[...] = velocity
            self._seen, self._interval = pose, np.inf
            self._moves += 1
        self._moved_without_twist = velocity is None
        self.advancing = self.advancing or self._moved_without_twist

    def advance(self, dt: float, reader: Any = None) -> None:
        """One step of ``dt`` s of ``reader`` (the controller's or MPC's step hooks; None
        for one anonymous clock) has begun: after a :meth:`set_pose` without a twist,
        write the twist of the move since the previous one, over the time this reader
        stepped between them (world frame, about the pose's origin), and start every
        reader's clock from this move; a twist not renewed for twice the time between
        moves becomes 0.

        Args:
            dt: the step, s.
            reader: whose clock the step counts on (weakly referenced).
        """
        clock = self if reader is None else reader
        start, elapsed = self._elapsed.get(clock, (self._moves, 0.0))
        # a reader's first step after another's estimate is the step of that move: 0 s since
        elapsed = elapsed + dt if start == self._moves else 0.0
        if self._moved_without_twist:
            pose = self.pose
            if self._seen is not None:
                span, seen, twist = elapsed or dt, self._seen, self._view("twist")
                twist[:3] = (pose[:3, 3] - seen[:3, 3]) / span
                turned = not np.array_equal(pose[:3, :3], seen[:3, :3])  # (a log costs far more)
                twist[3:] = so3_log(pose[:3, :3] @ seen[:3, :3].T) / span if turned else 0.0
                self._interval = span
            self._seen, self._moved_without_twist = pose, False
            self._moves, elapsed = self._moves + 1, 0.0  # every reader's clock starts again
        elif elapsed > 2.0 * self._interval:
            self._view("twist")[...] = 0.0
            self._interval, self.advancing = np.inf, False
        self._elapsed[clock] = (self._moves, elapsed)

    def __repr__(self) -> str:
        return f"Obstacle({self.shape!r}, name={self.name!r})"
