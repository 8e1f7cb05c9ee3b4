"""Inverse kinematics: :func:`solve_ik` by the notes' methods (see :mod:`qpik.ik.solve`)."""

from qpik.ik.batch import BatchResult, solve_ik_batch
from qpik.ik.reachability import ReachabilityMap, reachability
from qpik.ik.result import IKResult
from qpik.ik.solve import METHODS, IKMethod, register_method, solve_ik, unregister_method

__all__ = [
    "METHODS",
    "BatchResult",
    "IKMethod",
    "IKResult",
    "ReachabilityMap",
    "reachability",
    "register_method",
    "solve_ik",
    "solve_ik_batch",
    "unregister_method",
]
