"""Planar arms in the x–y plane: the lecture notes' two-link arm (§4.1) and an n-link chain."""

from __future__ import annotations

import math

from qpik._checks import integer, positive
from qpik.collision.geometry import capsules_between_origins
from qpik.dh import DHRow
from qpik.robot import Robot


def planar_2link(l1: float = 1.0, l2: float = 1.0, v_max: float = math.pi) -> Robot:
    r"""The notes' two-link planar arm (§4.1): link lengths ``l1``, ``l2`` (m), joints about z.

    Its tip position is :math:`(l_1 c_1 + l_2 c_{12},\ l_1 s_1 + l_2 s_{12})` and the
    determinant of the x–y Jacobian is :math:`l_1 l_2 \sin\theta_2`, singular at
    :math:`\theta_2 = 0, \pi`. Joint ranges ±π; ``v_max`` (rad/s) is a modelling choice.
    ``geometry``: a capsule of radius ``0.05 · l_i`` around each link.

    Args:
        l1, l2: the link lengths, > 0, m.
        v_max: the joints' velocity limit, rad/s.

    Returns:
        Robot: two revolute joints, frames ``base``, ``link1``, ``link2``, ``tool``.

    Raises:
        InvalidInputError: a length that is not positive.
    """
    rows = [
        DHRow(a=positive(length, name), alpha=0.0, d=0.0, v_max=v_max)
        for length, name in ((l1, "l1"), (l2, "l2"))
    ]
    robot = Robot.from_dh(rows, name="planar_2link")
    robot.add_geometry(capsules_between_origins(robot, [0.05 * l1, 0.05 * l2, 0.05 * l2]))
    return robot


def planar_chain(n: int, link_length: float | None = None, v_max: float = math.pi) -> Robot:
    """An ``n``-link planar chain in the x–y plane (redundant for n > 3 in the plane).

    ``link_length`` defaults to ``1/n`` so that the reach is 1 m whatever ``n``.
    ``geometry``: a capsule of radius ``0.05 · link_length`` around each link.

    Args:
        n: the number of links, an integer ≥ 1.
        link_length: each link's length, > 0, m (default 1/n).
        v_max: the joints' velocity limit, rad/s.

    Returns:
        Robot: n revolute joints about z.

    Raises:
        InvalidInputError: ``n`` is not an integer ≥ 1, or a length that is not positive.
    """
    integer(n, "n", 1)
    length = 1.0 / n if link_length is None else positive(link_length, "link_length")
    rows = [DHRow(a=length, alpha=0.0, d=0.0, v_max=v_max) for _ in range(n)]
    robot = Robot.from_dh(rows, name=f"planar_chain_{n}")
    robot.add_geometry(capsules_between_origins(robot, 0.05 * length))
    return robot
