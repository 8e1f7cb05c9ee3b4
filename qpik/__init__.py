"""qpik: constrained-QP motion control for robot arms.

Robots from DH tables, URDF files or the built-in library (``qpik.robots``);
kinematics compiled once from one CasADi graph; manipulability measures and the
lecture notes' pseudo-inverses.
"""

from qpik import collision, constraints, mpc, rmrc, robots, solvers, spatial, tasks
from qpik.controller import Controller, StepInfo
from qpik.exceptions import (
    BatchError,
    ConcurrentUseError,
    ExportError,
    FrameNotFoundError,
    InfeasibleError,
    InvalidInputError,
    QpikError,
    SolverError,
)
from qpik.ik import BatchResult, IKResult, ReachabilityMap, reachability, solve_ik, solve_ik_batch
from qpik.manipulability import manipulability, nullspace, pinv, singular_directions
from qpik.mpc import MPC
from qpik.robot import Robot
from qpik.standalone import export

__version__ = "0.1.0"

__all__ = [
    "MPC",
    "BatchError",
    "BatchResult",
    "ConcurrentUseError",
    "Controller",
    "ExportError",
    "FrameNotFoundError",
    "IKResult",
    "InfeasibleError",
    "InvalidInputError",
    "QpikError",
    "ReachabilityMap",
    "Robot",
    "SolverError",
    "StepInfo",
    "collision",
    "constraints",
    "export",
    "manipulability",
    "mpc",
    "nullspace",
    "pinv",
    "reachability",
    "rmrc",
    "robots",
    "singular_directions",
    "solve_ik",
    "solve_ik_batch",
    "solvers",
    "spatial",
    "tasks",
]
