"""Track an orientation: the orientation rows of a frame task alone."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from qpik import spatial
from qpik._checks import finite_array
from qpik.tasks.pose_task import LM_DAMPING, PoseTask


class OrientationTask(PoseTask):
    r"""Turn a frame to :math:`R_d`: error :math:`e_R = \log(R_d R^T)` (or the quaternion
    difference), :math:`A = E(e_R) J_\omega`, :math:`\dot x_{ff} = F(e_R)\,\omega_d` as in
    :mod:`qpik.tasks.pose_task`; position is free.

    Args:
        frame: the frame to turn (default the robot's tip).
        weight: w ≥ 0, a scalar or one per row (residual in rad/s).
        gain: :math:`\gamma` in 1/s, or ``None`` for 1/dt.
        lm_damping: :math:`\mu` ≥ 0 (see :class:`Task`).
        priority: the priority level, an integer ≥ 0 (0 is the highest).
        orientation: ``"rotation_vector"`` or ``"quaternion"`` (see :class:`PoseTask`).
    """

    has_position: ClassVar[bool] = False

    def __init__(
        self,
        frame: str | None = None,
        weight: float = 1.0,
        gain: float | None = None,
        lm_damping: float = LM_DAMPING,
        priority: int = 0,
        orientation: str = "rotation_vector",
        name: str | None = None,
    ) -> None:
        super().__init__(frame, weight, gain, lm_damping, priority, orientation, name)

    def set_target(self, T: Any, twist: Any = None) -> None:
        """Set the target orientation.

        Args:
            T: the target rotation, 3×3 (world frame), or a 4×4 pose whose position is ignored.
            twist: the target's angular velocity, shape ``(3,)`` (rad/s), or a full twist
                ``[v; ω]``, shape ``(6,)`` (default zero).

        Raises:
            InvalidInputError: a wrong shape, a non-finite value or not a rotation.
        """
        if np.shape(T) == (3, 3):
            T = spatial.transform(finite_array(T, "target", (3, 3)))
        if twist is not None and np.shape(twist) == (3,):
            twist = np.r_[np.zeros(3), finite_array(twist, "twist", (3,))]
        super().set_target(T, twist)
