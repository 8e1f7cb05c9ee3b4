r"""Cartesian tracking of a frame: position and orientation towards a moving target."""

from __future__ import annotations

import numpy as np

from qpik._checks import non_negative
from qpik.tasks.pose_task import LM_DAMPING, PoseTask


class FrameTask(PoseTask):
    r"""Track a target pose :math:`T_d = (R_d, p_d)` with a feed-forward twist
    :math:`(v_d, \omega_d)`: the notes' direct error correction (§4.4.2).

    Error :math:`e = [p_d - p;\ e_R]` (six rows, world frame; :mod:`qpik.tasks.pose_task`
    gives it and its exact :math:`A = -\partial e/\partial q`), so the QP term is

    .. math:: \| W^{1/2}(A\dot q - \dot x_{ff} - \gamma e)\|^2 + \mu\,\ell\,\|W^{1/2}e\|\,\|\dot q\|^2

    with ``position_weight`` on the three position rows and ``orientation_weight`` on the
    three orientation rows of W (a pink/mink ``cost`` c is a weight c²), gain
    :math:`\gamma` in 1/s (``None`` = 1/dt) and ``lm_damping`` :math:`\mu` (default
    :data:`~qpik.tasks.pose_task.LM_DAMPING`; :math:`\ell` =
    :data:`~qpik.tasks.base.LM_LEVER`), which brings the arm to rest when the target is
    out of reach.

    Args:
        frame: the frame to move (default the robot's tip).
        position_weight: weight ≥ 0 of the three position rows (residual in m/s).
        orientation_weight: weight ≥ 0 of the three orientation rows (residual in rad/s).
        gain: :math:`\gamma` in 1/s, or ``None`` for 1/dt.
        lm_damping: :math:`\mu` ≥ 0; 0 for the undamped notes' QP.
        priority: the priority level, an integer ≥ 0 (0 is the highest).
        orientation: ``"rotation_vector"`` or ``"quaternion"`` (see :class:`PoseTask`).

    Raises:
        InvalidInputError: a negative weight, a bad gain or damping, or an unknown
            ``orientation``.
    """

    def __init__(
        self,
        frame: str | None = None,
        position_weight: float = 1.0,
        orientation_weight: float = 1.0,
        gain: float | None = None,
        lm_damping: float = LM_DAMPING,
        priority: int = 0,
        orientation: str = "rotation_vector",
        name: str | None = None,
    ) -> None:
        weight = np.r_[
            np.full(3, non_negative(position_weight, "position_weight")),
            np.full(3, non_negative(orientation_weight, "orientation_weight")),
        ]
        super().__init__(frame, weight, gain, lm_damping, priority, orientation, name)

    @property
    def position_weight(self) -> float:
        """The weight of the position rows (live)."""
        return float(self._view("weight")[0])

    @position_weight.setter
    def position_weight(self, value: float) -> None:
        self._view("weight")[:3] = non_negative(value, "position_weight")

    @property
    def orientation_weight(self) -> float:
        """The weight of the orientation rows (live)."""
        return float(self._view("weight")[3])

    @orientation_weight.setter
    def orientation_weight(self, value: float) -> None:
        self._view("weight")[3:] = non_negative(value, "orientation_weight")

    def _weights_text(self) -> str:
        return f"position_weight={self.position_weight:g}, orientation_weight={self.orientation_weight:g}"
