"""Track a point: the position rows of a frame task alone."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from qpik import spatial
from qpik._checks import finite_array
from qpik.tasks.pose_task import LM_DAMPING, PoseTask


class PositionTask(PoseTask):
    r"""Move a frame's origin to :math:`p_d`: error :math:`e = p_d - p`, :math:`A = J_v`,
    :math:`\dot x_{ff} = v_d`, term :math:`w\,\|J_v\dot q - v_d - \gamma e\|^2`; orientation
    is free.

    Args:
        frame: the frame whose origin moves (default the robot's tip).
        weight: w ≥ 0, a scalar or one per row (x, y, z; residual in m/s).
        gain: :math:`\gamma` in 1/s, or ``None`` for 1/dt.
        lm_damping: :math:`\mu` ≥ 0 (see :class:`Task`).
        priority: the priority level, an integer ≥ 0 (0 is the highest).
    """

    has_orientation: ClassVar[bool] = False

    def __init__(
        self,
        frame: str | None = None,
        weight: float = 1.0,
        gain: float | None = None,
        lm_damping: float = LM_DAMPING,
        priority: int = 0,
        name: str | None = None,
    ) -> None:
        super().__init__(frame, weight, gain, lm_damping, priority, "rotation_vector", name)

    def set_target(self, T: Any, twist: Any = None) -> None:
        """Set the target position.

        Args:
            T: the target position, shape ``(3,)`` (m, world frame), or a 4×4 pose whose
                rotation is ignored.
            twist: the target's linear velocity, shape ``(3,)`` (m/s), or a full twist
                ``[v; ω]``, shape ``(6,)`` (default zero).

        Raises:
            InvalidInputError: a wrong shape or a non-finite value.
        """
        if np.shape(T) == (3,):
            T = spatial.translation(finite_array(T, "target", (3,)))
        if twist is not None and np.shape(twist) == (3,):
            twist = np.r_[finite_array(twist, "twist", (3,)), np.zeros(3)]
        super().set_target(T, twist)
