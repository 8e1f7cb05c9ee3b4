r"""The notes' iterated Jacobian (§4.4.1): Newton–Raphson on the pose.

.. math:: \Delta x = [p_d - p;\ 2\,\hat n(\Delta\mathbf q)],\qquad \Delta q = J^\dagger \Delta x,
          \qquad q \leftarrow \mathrm{clip}(q + \Delta q)

with :math:`\Delta\mathbf q = \mathbf q_d * \mathbf q^{-1}` the quaternion difference
(:func:`qpik.spatial.orientation_error` with ``"quaternion"``), :math:`J` the geometric
Jacobian and :math:`J^\dagger` its Moore–Penrose pseudo-inverse
(:math:`J^T(JJ^T)^{-1}` for an arm with at least as many joints as rows,
:math:`(J^TJ)^{-1}J^T` otherwise; a 1e-12 regularisation only guards exact
singularities). It stops when the error is within tolerance or :math:`\Delta q` vanishes.
"""

from __future__ import annotations

import casadi as ca

from qpik import spatial
from qpik.ik.iteration import IterativeMethod
from qpik.robot import Robot

_GUARD = 1e-12


def newton_step(robot: Robot, frame: str, q: ca.SX, T: ca.SX, position_only: bool) -> ca.SX:
    """:math:`\\Delta q = J^\\dagger\\Delta x` of the module docstring, as SX."""
    chain = robot.symbolic
    pose, target = chain.pose(frame), ca.reshape(T, 4, 4).T
    J = chain.jacobian(frame)
    dx = target[:3, 3] - pose[:3, 3]
    if position_only:
        J = J[:3, :]
    else:
        dx = ca.vertcat(dx, spatial.orientation_error(pose[:3, :3], target[:3, :3], "quaternion"))
    m, n = J.shape
    if n >= m:
        return J.T @ ca.solve(J @ J.T + _GUARD * ca.SX.eye(m), dx)
    return ca.solve(J.T @ J + _GUARD * ca.SX.eye(n), J.T @ dx)


class IteratedJacobian(IterativeMethod):
    name = "newton"

    def step(
        self, robot: Robot, error: ca.Function, q: ca.SX, T: ca.SX, lo: ca.SX, hi: ca.SX, mu: ca.SX
    ) -> tuple[ca.SX, ca.SX, ca.SX]:
        dq = newton_step(robot, self.target.frame, q, T, self.target.position_only)
        q_next = ca.fmin(ca.fmax(q + dq, lo), hi)
        return q_next, mu, ca.norm_2(q_next - q)
