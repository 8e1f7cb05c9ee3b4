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
    is free."""

    has_orientation: ClassVar[bool] = False

    def __init__(
        self,
        frame: str | None = None,
        weight: float = 1.0,
        gain: float | None = None,
        lm_damping: float = LM_DAMPING,
        priority: int = 0,
    ) -> None:
        super().__init__(frame, weight, gain, lm_damping, priority, "rotation_vector")

    def set_target(self, T: Any, twist: Any = None) -> None:
        """Target position: a 3-vector or a 4×4 pose (its rotation is ignored); ``twist`` is
        the linear velocity (3) or a full twist (6)."""
        if np.shape(T) == (3,):
            T = spatial.translation(finite_array(T, "target", (3,)))
        if twist is not None and np.shape(twist) == (3,):
            twist = np.r_[finite_array(twist, "twist", (3,)), np.zeros(3)]
        super().set_target(T, twist)
