"""Inverse kinematics: :func:`solve_ik` by the notes' methods (see :mod:`qpik.ik.solve`)."""

from qpik.ik.result import IKResult
from qpik.ik.solve import METHODS, solve_ik

__all__ = ["METHODS", "IKResult", "solve_ik"]
