"""URDF loading: real-file features, chain selection, and every malformed-file error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import qpik

ARM = """
<robot name="arm">
  <link name="base_link">
    <visual><geometry><mesh filename="package://arm_description/meshes/base.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://arm_description/meshes/base.stl"/></geometry></collision>
  </link>
  <link name="upper"><visual><geometry><mesh filename="package://missing/upper.dae"/></geometry></visual></link>
  <link name="fore"/>
  <link name="tool0"/>
  <link name="camera"/>
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/><child link="upper"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="2.0" effort="100"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/>
    <origin xyz="0.4 0 0" rpy="1.5707963 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" velocity="3.0" effort="50"/>
  </joint>
  <joint name="flange" type="fixed">
    <parent link="fore"/><child link="tool0"/><origin xyz="0.3 0 0"/>
  </joint>
  <joint name="camera_mount" type="fixed">
    <parent link="upper"/><child link="camera"/><origin xyz="0.1 0 0.05"/>
  </joint>
</robot>
"""


def test_loads_a_branching_tree_with_package_meshes_given_a_tip(tmp_path: Path) -> None:
    path = tmp_path / "arm.urdf"
    path.write_text(ARM)
    for source in (path, str(path), ARM):  # its meshes are not on disk: kinematics only
        robot = qpik.Robot.from_urdf(source, tip="tool0", geometry=False)
        assert robot.name == "arm"
        assert robot.joint_names == ("shoulder", "elbow")
        assert robot.frame_names == ("base_link", "upper", "fore", "tool0")
        np.testing.assert_allclose(robot.q_min, [-3, -2.5])
        np.testing.assert_allclose(robot.v_max, [2.0, 3.0])
        np.testing.assert_allclose(robot.fk(np.zeros(2))[:3, 3], [0.7, 0.0, 0.3], atol=1e-12)
    camera = qpik.Robot.from_urdf(ARM, tip="camera", geometry=False)
    assert camera.frame_names == ("base_link", "upper", "camera")
    assert camera.n == 1


def test_sub_chain_from_a_chosen_base() -> None:
    robot = qpik.Robot.from_urdf(ARM, base="upper", tip="tool0")
    assert robot.joint_names == ("elbow",)
    np.testing.assert_allclose(robot.fk(np.zeros(1))[:3, 3], [0.7, 0.0, 0.0], atol=1e-12)


def test_missing_velocity_means_no_limit_and_continuous_has_no_range() -> None:
    text = """<robot name="r"><link name="a"/><link name="b"/>
      <joint name="j" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/></joint>
      </robot>"""
    robot = qpik.Robot.from_urdf(text)
    assert np.isinf(robot.q_min[0]) and np.isinf(robot.q_max[0]) and np.isinf(robot.v_max[0])
    assert robot.q_neutral[0] == 0.0


def _chain(joint: str, links: str = '<link name="a"/><link name="b"/>') -> str:
    return f'<robot name="r">{links}{joint}</robot>'


HINGE = (
    '<joint name="j" type="revolute"><parent link="a"/><child link="{child}"/>'
    '<limit lower="-1" upper="1" velocity="1"/></joint>'
)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("<robot", "well-formed"),
        ("<model/>", "root element"),
        (_chain(HINGE.format(child="c")), "child link 'c' is not defined"),
        (
            _chain('<joint name="j" type="screw"><parent link="a"/><child link="b"/></joint>'),
            "unknown joint type 'screw'",
        ),
        (
            _chain('<joint name="j" type="floating"><parent link="a"/><child link="b"/></joint>'),
            "floating joints are not supported",
        ),
        (
            _chain('<joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint>'),
            "needs a <limit",
        ),
        (
            _chain(
                '<joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
                '<limit lower="1" upper="-1"/></joint>'
            ),
            "lower 1.0 > upper -1.0",
        ),
        (
            _chain(
                '<joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
                '<origin xyz="0 nan 0"/><limit lower="-1" upper="1"/></joint>'
            ),
            "finite numbers",
        ),
        (
            _chain(
                '<joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
                '<axis xyz="0 0 0"/><limit lower="-1" upper="1"/></joint>'
            ),
            "axis is zero",
        ),
        (
            _chain('<joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint>'),
            "no moving joint",
        ),
        (
            _chain(HINGE.format(child="b") + HINGE.replace('name="j"', 'name="k"').format(child="b")),
            "two parents",
        ),
        (
            _chain(
                HINGE.format(child="b") + '<joint name="k" type="fixed"><parent link="b"/>'
                '<child link="a"/></joint>'
            ),
            "cycle",
        ),
    ],
)
def test_malformed_files_raise_invalid_input(text: str, message: str) -> None:
    with pytest.raises(qpik.InvalidInputError, match=message):
        qpik.Robot.from_urdf(text)


def test_chain_selection_errors() -> None:
    with pytest.raises(qpik.InvalidInputError, match="branches at link 'upper'"):
        qpik.Robot.from_urdf(ARM)
    with pytest.raises(qpik.InvalidInputError, match="not on a chain from base 'fore'"):
        qpik.Robot.from_urdf(ARM, base="fore", tip="camera")
    with pytest.raises(qpik.InvalidInputError, match="tip link 'hand' is not in the URDF"):
        qpik.Robot.from_urdf(ARM, tip="hand")
    with pytest.raises(qpik.InvalidInputError, match="base link 'floor'"):
        qpik.Robot.from_urdf(ARM, base="floor", tip="tool0")
    with pytest.raises(qpik.InvalidInputError, match="not found"):
        qpik.Robot.from_urdf("/nonexistent/arm.urdf")
    two_roots = (
        '<robot name="r"><link name="a"/><link name="b"/><link name="c"/>'
        + HINGE.format(child="b")
        + "</robot>"
    )
    with pytest.raises(qpik.InvalidInputError, match="2 root links"):
        qpik.Robot.from_urdf(two_roots)


def test_export_keeps_continuous_and_prismatic_joints() -> None:
    from tests.test_kinematics import MIXED_URDF

    robot = qpik.Robot.from_urdf(MIXED_URDF)
    again = qpik.Robot.from_urdf(robot.to_urdf())
    assert [j.kind for j in again.joints] == ["prismatic", "revolute", "revolute"]
    assert np.isinf(again.q_max[1])
    q = np.array([0.1, 2.0, -0.5])
    np.testing.assert_allclose(again.fk(q), robot.fk(q), atol=1e-12)


def test_mimic_joint_on_the_chain_is_rejected_but_allowed_elsewhere() -> None:
    text = ARM.replace(
        '<joint name="elbow" type="revolute">',
        '<joint name="elbow" type="revolute"><mimic joint="shoulder"/>',
    )
    with pytest.raises(qpik.InvalidInputError, match="'elbow' on the chain mimics"):
        qpik.Robot.from_urdf(text, tip="tool0")
    assert qpik.Robot.from_urdf(text, tip="camera", geometry=False).n == 1  # elbow is not on this chain
