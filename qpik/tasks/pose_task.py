r"""What frame, position and orientation tasks share: a target pose, its twist, and
the exact derivative of the pose error.

Error (world frame): :math:`e_p = p_d - p` and :math:`e_R = \log(R_d R^T)`
(``orientation="rotation_vector"``) or twice the vector part of
:math:`\Delta q = q_d * q^{-1}` (``"quaternion"``, the notes' §4.4.1). Its exact task
matrix and feed-forward (:math:`A = -\partial e/\partial q`, :math:`\dot x_{ff} = \dot e`
from the target's motion):

.. math::
   A = \begin{bmatrix} J_v \\ E(e_R)\,J_\omega \end{bmatrix},\qquad
   \dot x_{ff} = \begin{bmatrix} v_d \\ F(e_R)\,\omega_d \end{bmatrix}

with :math:`E = J_r^{-1}(e_R)`, :math:`F = J_l^{-1}(e_R)` for the rotation vector and
:math:`E = |\psi| I + \tfrac12[e_R]`, :math:`F = |\psi| I - \tfrac12[e_R]` for the
quaternion error; both are :math:`I` at :math:`e_R = 0`, so near the target the task
asks for the notes' :math:`\dot q = J^\dagger(\dot x + \gamma\Delta x)`.
"""

from __future__ import annotations

from typing import Any, ClassVar

import casadi as ca
import numpy as np

from qpik import spatial
from qpik._checks import finite_array, rigid_transform, rigid_transforms
from qpik.context import BuildContext
from qpik.exceptions import InvalidInputError
from qpik.tasks.base import Task

_KINDS = ("rotation_vector", "quaternion")
LM_DAMPING = 1.0
r"""The default ``lm_damping`` :math:`\mu` of the pose tasks. With none, a target out of
reach left the arm chattering at its velocity limits, every joint flipping sign every
step (the least-squares step along a stretched arm's singular direction is unbounded);
with :math:`\mu = 1` the damping :math:`\mu\,\ell\,\|W^{1/2}e\|` (see
:data:`~qpik.tasks.base.LM_LEVER`) brings it to rest at the closest pose it can reach,
and near a target, where :math:`\|e\|` is small, it costs little. Pass
``lm_damping=0`` for the undamped notes' QP, or to match a peer library's default."""


class PoseTask(Task):
    r"""Base of :class:`FrameTask`, :class:`PositionTask` and :class:`OrientationTask`:
    subclasses say which error rows they keep (``position``, ``orientation``).

    Args:
        frame: the frame to move (default the robot's tip); fixed after the build.
        weight: W, a scalar ≥ 0 or one value per error row.
        gain: :math:`\gamma` in 1/s, or ``None`` for 1/dt.
        lm_damping: :math:`\mu` ≥ 0 (see :class:`Task`).
        priority: the priority level, an integer ≥ 0 (0 is the highest).
        orientation: the orientation error, ``"rotation_vector"`` (:math:`\log(R_d R^T)`)
            or ``"quaternion"`` (the notes' §4.4.1); fixed after the build.

    Raises:
        InvalidInputError: an unknown ``orientation``, or a bad weight, gain or damping.
    """

    fixed_after_build = ("frame", "orientation")

    def error_parts(self) -> dict[str, slice]:
        if self.has_position and self.has_orientation:
            return {"position": slice(0, 3), "orientation": slice(3, 6)}
        return {}

    has_position: ClassVar[bool] = True
    has_orientation: ClassVar[bool] = True

    def __init__(
        self,
        frame: str | None,
        weight: Any,
        gain: float | None,
        lm_damping: float,
        priority: int,
        orientation: str,
        name: str | None = None,
    ) -> None:
        if orientation not in _KINDS:
            raise InvalidInputError(f"orientation must be one of {_KINDS}, got {orientation!r}")
        super().__init__(weight, gain, lm_damping, priority, name)
        self.frame = frame
        self.orientation = orientation
        self._ready = False
        self.parameter("target", np.eye(4))  # row-major 4×4
        self.parameter("twist", np.zeros(6))

    @property
    def ready(self) -> bool:
        return self._ready

    @property
    def target(self) -> np.ndarray:
        """The current target pose, 4×4 (m)."""
        return self._view("target").reshape(4, 4).copy()

    def set_target(self, T: Any, twist: Any = None) -> None:
        """Set the target pose and its twist. The new target reaches every controller using
        this task at its next step.

        Args:
            T: the target pose, a 4×4 rigid transform in the world frame (m).
            twist: the target's twist ``[v; ω]``, shape ``(6,)``, world frame, m/s and rad/s
                (default zero): the feed-forward of a moving target.

        Raises:
            InvalidInputError: ``T`` is not a rigid transform, or ``twist`` not 6 finite values.
        """
        self._view("target")[...] = self.stage_target(T)[1]
        self._view("twist")[...] = 0.0 if twist is None else finite_array(twist, "twist", (6,))
        self._ready = True

    def stage_target(self, value: Any) -> tuple[str, np.ndarray]:
        """``("target", the pose row-major)`` for a 4×4 rigid transform.

        Args:
            value: a 4×4 rigid transform (m).

        Returns:
            tuple[str, numpy.ndarray]: ``"target"`` and shape ``(16,)``.
        """
        return "target", rigid_transform(value, "target").reshape(-1)

    def stage_targets(self, values: Any, count: int) -> tuple[str, np.ndarray]:
        """``("target", (count, 16) poses row-major)``, checked at once.

        Args:
            values: ``count`` 4×4 rigid transforms, shape ``(count, 4, 4)`` (m).
            count: the number of stages.

        Returns:
            tuple[str, numpy.ndarray]: ``"target"`` and shape ``(count, 16)``.
        """
        return "target", rigid_transforms(values, "targets", count).reshape(count, 16)

    # -- the error and its exact derivative ---------------------------------------------------

    def _frame(self, ctx: BuildContext) -> str:
        return ctx.robot.tip if self.frame is None else self.frame

    def error(self, ctx: BuildContext) -> ca.SX:
        pose = ctx.chain.pose(self._frame(ctx))
        T_d = ca.reshape(ctx.params["target"], 4, 4).T
        parts = []
        if self.has_position:
            parts.append(T_d[:3, 3] - pose[:3, 3])
        if self.has_orientation:
            R, R_d = pose[:3, :3], T_d[:3, :3]
            parts.append(
                spatial.so3_log(R_d @ R.T)
                if self.orientation == "rotation_vector"
                else spatial.orientation_error(R, R_d, "quaternion")
            )
        return ca.vertcat(*parts)

    def _maps(self, e_R: ca.SX) -> tuple[ca.SX, ca.SX]:
        """E and F of the module docstring."""
        if self.orientation == "rotation_vector":
            return spatial.so3_right_jacobian_inverse(e_R), spatial.so3_left_jacobian_inverse(e_R)
        psi = ca.sqrt(ca.fmax(0.0, 1.0 - ca.dot(e_R, e_R) / 4.0))
        return psi * ca.DM.eye(3) + 0.5 * spatial.skew(e_R), psi * ca.DM.eye(3) - 0.5 * spatial.skew(e_R)

    def jacobian(self, ctx: BuildContext, error: ca.SX) -> ca.SX:
        J = ctx.chain.jacobian(self._frame(ctx))
        rows = [J[:3, :]] if self.has_position else []
        if self.has_orientation:
            rows.append(self._maps(error[-3:])[0] @ J[3:, :])
        return ca.vertcat(*rows)

    def feedforward(self, ctx: BuildContext, error: ca.SX) -> ca.SX:
        twist = ctx.params["twist"]
        rows = [twist[:3]] if self.has_position else []
        if self.has_orientation:
            rows.append(self._maps(error[-3:])[1] @ twist[3:])
        return ca.vertcat(*rows)

    def _weights_text(self) -> str:
        return f"weight={self.weight:g}"

    def __repr__(self) -> str:
        frame = "tip" if self.frame is None else repr(self.frame)
        name = type(self).__name__
        return f"{name}({frame}, {self._weights_text()}, gain={self.gain}, priority={self.priority})"
