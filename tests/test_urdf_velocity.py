"""A URDF joint's ``velocity="0"`` is read as "not given" (qpik.urdf's module docstring)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import qpik
from qpik import constraints as qc

_URDF = """<robot name="pendulum">
  <link name="base"/><link name="link1"/><link name="link2"/>
  <joint name="shoulder" type="continuous">
    <parent link="base"/><child link="link1"/><axis xyz="0 1 0"/>
    <limit effort="30" velocity="{shoulder}"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="link1"/><child link="link2"/><origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="30" velocity="{elbow}"/>
  </joint>
</robot>"""


def test_a_zero_velocity_limit_is_not_given() -> None:
    """example-robot-data's double pendulum writes ``velocity="0"`` on both joints: read as
    no limit (inf) joint by joint, beside a joint that gives one."""
    robot = qpik.Robot.from_urdf(_URDF.format(shoulder="0", elbow="1.5"), tip="link2", geometry=False)
    assert math.isinf(robot.v_max[0])
    assert robot.v_max[1] == 1.5


def test_a_velocity_limit_given_elsewhere_bounds_such_a_joint() -> None:
    """``JointVelocityLimits(v_max=...)`` is the way to bound it: the command stays within."""
    robot = qpik.Robot.from_urdf(_URDF.format(shoulder="0", elbow="0"), tip="link2", geometry=False)
    posture = qpik.tasks.PostureTask(robot.q_neutral)
    controller = qpik.Controller(robot, [posture], [qc.JointVelocityLimits(v_max=2.0)])
    qd = controller.step(robot.q_neutral + 1.0, 0.01)
    assert np.max(np.abs(qd)) == pytest.approx(2.0)


@pytest.mark.parametrize("bad", ["-1", "nan"])
def test_a_negative_or_nan_velocity_limit_is_refused_naming_the_joint(bad: str) -> None:
    with pytest.raises(qpik.InvalidInputError, match=r"elbow.*velocity"):
        qpik.Robot.from_urdf(_URDF.format(shoulder="1", elbow=bad), tip="link2", geometry=False)
