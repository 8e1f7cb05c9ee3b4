"""Tasks: least-squares terms of the per-step QP (one file per task).

A task is its error (:class:`Task`); :class:`RateTask` is for terms on the rates.
"""

from qpik.context import BuildContext
from qpik.tasks.base import RateTask, Task, TaskEvaluation, TaskObjective
from qpik.tasks.damping_task import DampingTask
from qpik.tasks.drift_correction_task import DriftCorrectionTask
from qpik.tasks.frame_task import FrameTask
from qpik.tasks.manipulability_task import ManipulabilityTask
from qpik.tasks.orientation_task import OrientationTask
from qpik.tasks.pose_task import PoseTask
from qpik.tasks.position_task import PositionTask
from qpik.tasks.posture_task import PostureTask

__all__ = [
    "BuildContext",
    "DampingTask",
    "DriftCorrectionTask",
    "FrameTask",
    "ManipulabilityTask",
    "OrientationTask",
    "PoseTask",
    "PositionTask",
    "PostureTask",
    "RateTask",
    "Task",
    "TaskEvaluation",
    "TaskObjective",
]
