r"""Symbolic forward kinematics and geometric Jacobians of a chain, as CasADi SX.

Walking the chain (see :mod:`qpik.chain`) gives, for every named frame, its pose
:math:`{}^0T_f(q)`. The geometric Jacobian of a point :math:`p` attached to frame
``f`` is assembled column by column from the joints that precede ``f``:

.. math::
   J_j = \begin{bmatrix} \hat z_j \times (p - o_j) \\ \hat z_j \end{bmatrix}
   \ \text{(revolute)}, \qquad
   J_j = \begin{bmatrix} \hat z_j \\ 0 \end{bmatrix} \ \text{(prismatic)},

where :math:`\hat z_j` is joint j's axis and :math:`o_j` a point on it, both in
the world frame. Rows are ``[linear; angular]``, world-aligned; columns of joints
after ``f`` are zero.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from qpik import spatial
from qpik.chain import Fixed, Joint, Move, Step
from qpik.exceptions import FrameNotFoundError


@dataclass(frozen=True)
class _JointPlacement:
    axis: ca.SX  # world axis, 3×1
    origin: ca.SX  # world point on the axis, 3×1
    revolute: bool


class SymbolicChain:
    """The symbolic kinematics of one chain: ``pose(frame)``, ``jacobian(frame, point)``.

    ``q`` is the SX joint vector every expression depends on; use it to build
    CasADi functions, or substitute your own symbol with :meth:`pose_of` /
    :meth:`jacobian_of` style helpers via ``ca.substitute``.
    """

    def __init__(self, joints: Sequence[Joint], steps: Sequence[Step]) -> None:
        self.q = ca.SX.sym("q", len(joints))
        self._poses: dict[str, ca.SX] = {}
        self._before: dict[str, int] = {}  # frame -> number of placements preceding it
        self._placements: list[tuple[int, _JointPlacement]] = []
        T = ca.SX.eye(4)
        for step in steps:
            if isinstance(step, Fixed):
                T = T @ ca.DM(step.transform)
            elif isinstance(step, Move):
                joint = joints[step.joint]
                axis = np.asarray(joint.axis, dtype=float)
                value = self.q[step.joint] + joint.offset
                world_axis = T[:3, :3] @ ca.DM(axis)
                self._placements.append(
                    (step.joint, _JointPlacement(world_axis, T[:3, 3], joint.kind == "revolute"))
                )
                if joint.kind == "revolute":
                    motion = spatial.transform(spatial.rotation_about(axis, value))
                else:
                    motion = spatial.translation(value * ca.DM(axis))
                T = T @ motion
            else:
                self._poses[step.name] = T
                self._before[step.name] = len(self._placements)

    @property
    def frame_names(self) -> tuple[str, ...]:
        return tuple(self._poses)

    def joints_before(self, frame: str) -> int:
        """How many joints move ``frame`` (those before it on the chain)."""
        self.pose(frame)  # names the frame if unknown
        return self._before[frame]

    def pose(self, frame: str) -> ca.SX:
        """4×4 SX pose of ``frame`` in the world frame."""
        if frame not in self._poses:
            raise FrameNotFoundError(frame, self._poses)
        return self._poses[frame]

    def point(self, frame: str, offset: Sequence[float] | ca.SX | None = None) -> ca.SX:
        """World position of a point given in ``frame``'s coordinates (default its origin)."""
        T = self.pose(frame)
        if offset is None:
            return T[:3, 3]
        return T[:3, 3] + T[:3, :3] @ (offset if isinstance(offset, ca.SX) else ca.DM(offset))

    def jacobian(self, frame: str, offset: Sequence[float] | ca.SX | None = None) -> ca.SX:
        """6×n SX geometric Jacobian ``[linear; angular]`` of a point on ``frame``."""
        return self.jacobian_from(frame, *self.joint_axes(), self.point(frame, offset))

    def joint_axes(self) -> tuple[ca.SX, ca.SX]:
        """Every joint's world axis and a world point on it, as the columns of two 3×n SX
        matrices, in chain order (the inputs of :meth:`jacobian_from`)."""
        return (
            ca.horzcat(*(place.axis for _, place in self._placements)) if self._placements else ca.SX(3, 0),
            ca.horzcat(*(place.origin for _, place in self._placements)) if self._placements else ca.SX(3, 0),
        )

    def jacobian_from(self, frame: str, axes: ca.SX, origins: ca.SX, p: ca.SX) -> ca.SX:
        r"""The 6×n geometric Jacobian of the point p moving with ``frame``, from the joints'
        world ``axes`` :math:`z_k` and ``origins`` :math:`o_k` (:meth:`joint_axes`, or symbols
        standing for them): column k is :math:`[z_k \times (p - o_k);\ z_k]` for a revolute
        joint before the frame, :math:`[z_k; 0]` for a prismatic one, zero after it."""
        J = ca.SX.zeros(6, self.q.numel())
        for k, (joint, place) in enumerate(self._placements[: self._before[frame]]):
            if place.revolute:
                J[:3, joint] += ca.cross(axes[:, k], p - origins[:, k])
                J[3:, joint] += axes[:, k]
            else:
                J[:3, joint] += axes[:, k]
        return J
