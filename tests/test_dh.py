"""DH tables: row formats, both conventions, prismatic joints, and malformed rows."""

from __future__ import annotations

import math

import numpy as np
import pytest

import qpik
from qpik.dh import DHRow


def test_rows_as_tuples_mappings_and_dataclasses_agree() -> None:
    as_tuples = [(0.3, math.pi / 2, 0.1, 0.2, "revolute", -1.0, 1.0, 2.0), (0.2, 0.0, 0.0, 0.0)]
    as_maps = [
        dict(a=0.3, alpha=math.pi / 2, d=0.1, theta=0.2, q_min=-1.0, q_max=1.0, v_max=2.0),
        dict(a=0.2, alpha=0.0, d=0.0),
    ]
    as_rows = [DHRow(0.3, math.pi / 2, 0.1, 0.2, q_min=-1.0, q_max=1.0, v_max=2.0), DHRow(0.2, 0.0, 0.0)]
    robots = [qpik.Robot.from_dh(rows) for rows in (as_tuples, as_maps, as_rows)]
    q = np.array([0.4, -0.3])
    for robot in robots[1:]:
        np.testing.assert_allclose(robot.fk(q), robots[0].fk(q))
        np.testing.assert_allclose(robot.v_max, robots[0].v_max)
    assert robots[0].frame_names == ("base", "link1", "link2", "tool")
    assert robots[0].joint_names == ("joint1", "joint2")


def test_three_line_robot_from_a_dh_table() -> None:
    robot = qpik.Robot.from_dh([(1.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)])
    T = robot.fk([math.pi / 2, -math.pi / 2])
    np.testing.assert_allclose(T[:3, 3], [1.0, 1.0, 0.0], atol=1e-12)


def test_standard_and_modified_conventions_place_the_same_arm() -> None:
    # a two-link planar arm: standard rows carry a_i, modified rows a_{i-1}
    standard = qpik.Robot.from_dh([(0.5, 0, 0, 0), (0.3, 0, 0, 0)])
    modified = qpik.Robot.from_dh(
        [(0.0, 0, 0, 0), (0.5, 0, 0, 0)], convention="modified", tool=qpik.spatial.translation([0.3, 0, 0])
    )
    for q in ([0.2, 0.4], [-1.0, 2.0]):
        np.testing.assert_allclose(standard.fk(q), modified.fk(q), atol=1e-12)


def test_prismatic_row_adds_q_to_d() -> None:
    robot = qpik.Robot.from_dh(
        [dict(a=0.0, alpha=0.0, d=0.5, theta=0.3, joint="prismatic", q_min=-0.2, q_max=0.4)]
    )
    T = robot.fk([0.25])
    np.testing.assert_allclose(T[:3, 3], [0, 0, 0.75], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], qpik.spatial.rot_z(0.3), atol=1e-12)
    np.testing.assert_allclose(robot.jacobian([0.1]), np.array([[0, 0, 1, 0, 0, 0]]).T)


def test_base_and_tool_transforms() -> None:
    base = qpik.spatial.translation([0.0, 0.0, 1.0])
    tool = qpik.spatial.translation([0.1, 0.0, 0.0])
    robot = qpik.Robot.from_dh([(1.0, 0.0, 0.0, 0.0)], base=base, tool=tool)
    np.testing.assert_allclose(robot.fk([0.0])[:3, 3], [1.1, 0.0, 1.0])
    np.testing.assert_allclose(robot.fk([0.0], "base"), base)


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        ([], "at least one row"),
        ([(1.0, 0.0)], "expected \\(a, alpha, d"),
        ([(1.0, 0.0, float("nan"), 0.0)], "DH row 1 d must be finite"),
        ([(1.0, 0.0, 0.0, 0.0), (1.0, "x", 0.0, 0.0)], "DH row 2 alpha must be a number"),
        ([(1.0, 0.0, 0.0, 0.0, "spherical")], "joint must be 'revolute' or 'prismatic'"),
        ([dict(a=1.0, alpha=0.0)], "missing keys \\['d'\\]"),
        ([dict(a=1.0, alpha=0.0, d=0.0, length=2.0)], "unknown keys"),
        ([(1.0, 0.0, 0.0, 0.0, "revolute", 1.0, -1.0)], "q_min 1.0 > q_max -1.0"),
        ([(1.0, 0.0, 0.0, 0.0, "revolute", -1.0, 1.0, 0.0)], "v_max and a_max must be > 0"),
        ([42], "expected a DHRow"),
    ],
)
def test_malformed_rows_raise(rows: list, message: str) -> None:
    with pytest.raises(qpik.InvalidInputError, match=message):
        qpik.Robot.from_dh(rows)


def test_bad_convention_tool_and_neutral_raise() -> None:
    row = [(1.0, 0.0, 0.0, 0.0)]
    with pytest.raises(qpik.InvalidInputError, match="convention"):
        qpik.Robot.from_dh(row, convention="craig")  # type: ignore[arg-type]
    with pytest.raises(qpik.InvalidInputError, match="tool rotation block"):
        qpik.Robot.from_dh(row, tool=np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(qpik.InvalidInputError, match="base must have shape"):
        qpik.Robot.from_dh(row, base=np.eye(3))
    with pytest.raises(qpik.InvalidInputError, match="outside the joint limits"):
        qpik.Robot.from_dh(row, q_neutral=[4.0])
