"""FK and Jacobians of every built-in robot against independent computations."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from tests.conftest import random_q


def _dh_matrix(a: float, alpha: float, d: float, theta: float, modified: bool) -> np.ndarray:
    """The DH link transform written out entry by entry (Spong / Craig)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    if modified:
        return np.array(
            [[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]]
        )
    return np.array(
        [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
    )


def hand_dh(robot: qpik.Robot, q: np.ndarray, tool: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool pose and geometric Jacobian from the robot's DH rows, by the textbook recipe."""
    modified = robot.convention == "modified"
    T = np.eye(4)
    axes, origins, kinds = [], [], []
    for row, qi in zip(robot.dh, q, strict=True):
        revolute = row.joint == "revolute"
        theta = row.theta + (qi if revolute else 0.0)
        d = row.d + (0.0 if revolute else qi)
        if modified:  # the joint axis is z of the frame after this row's transform
            T = T @ _dh_matrix(row.a, row.alpha, d, theta, True)
            axes.append(T[:3, 2].copy())
            origins.append(T[:3, 3].copy())
        else:  # the joint axis is z of the frame before it
            axes.append(T[:3, 2].copy())
            origins.append(T[:3, 3].copy())
            T = T @ _dh_matrix(row.a, row.alpha, d, theta, False)
        kinds.append(revolute)
    T = T @ tool
    J = np.zeros((6, robot.n))
    for i, (z, o, revolute) in enumerate(zip(axes, origins, kinds, strict=True)):
        J[:, i] = np.concatenate((np.cross(z, T[:3, 3] - o), z)) if revolute else np.r_[z, 0, 0, 0]
    return T, J


def _tool_transform(robot: qpik.Robot) -> np.ndarray:
    if robot.name == "panda":
        return qpik.spatial.translation([0.0, 0.0, 0.107])
    return np.eye(4)


def test_fk_and_jacobian_match_hand_written_dh(builtin_robot: qpik.Robot) -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = random_q(builtin_robot, rng)
        T, J = hand_dh(builtin_robot, q, _tool_transform(builtin_robot))
        np.testing.assert_allclose(builtin_robot.fk(q), T, atol=1e-10)
        np.testing.assert_allclose(builtin_robot.jacobian(q), J, atol=1e-10)


def test_to_urdf_reloads_to_the_same_kinematics(builtin_robot: qpik.Robot) -> None:
    reloaded = qpik.Robot.from_urdf(builtin_robot.to_urdf(), tip="tool")
    assert reloaded.n == builtin_robot.n
    np.testing.assert_allclose(reloaded.q_min, builtin_robot.q_min)
    np.testing.assert_allclose(reloaded.v_max, builtin_robot.v_max)
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = random_q(builtin_robot, rng)
        for frame in builtin_robot.frame_names:
            np.testing.assert_allclose(reloaded.fk(q, frame), builtin_robot.fk(q, frame), atol=1e-10)
            np.testing.assert_allclose(
                reloaded.jacobian(q, frame), builtin_robot.jacobian(q, frame), atol=1e-10
            )


def finite_difference_jacobian(robot: qpik.Robot, q: np.ndarray, frame: str, h: float = 1e-6) -> np.ndarray:
    """Central differences of fk: linear part from positions, angular from log(T+ T-ᵀ)."""
    J = np.zeros((6, robot.n))
    for i in range(robot.n):
        step = np.zeros(robot.n)
        step[i] = h
        Tp, Tm = robot.fk(q + step, frame), robot.fk(q - step, frame)
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        J[3:, i] = qpik.spatial.so3_log(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * h)
    return J


def test_jacobian_matches_finite_differences_on_every_frame(builtin_robot: qpik.Robot) -> None:
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = random_q(builtin_robot, rng)
        for frame in builtin_robot.frame_names:
            np.testing.assert_allclose(
                builtin_robot.jacobian(q, frame),
                finite_difference_jacobian(builtin_robot, q, frame),
                atol=1e-6,
            )


MIXED_URDF = """
<robot name="mixed">
  <link name="world"/><link name="a"/><link name="b"/><link name="c"/><link name="d"/>
  <link name="e"/>
  <joint name="slide" type="prismatic">
    <parent link="world"/><child link="a"/>
    <origin xyz="0.1 0 0.2" rpy="0.3 0 0"/><axis xyz="0 1 1"/>
    <limit lower="-0.5" upper="0.5" velocity="0.4" effort="10"/>
  </joint>
  <joint name="spin" type="continuous">
    <parent link="a"/><child link="b"/>
    <origin xyz="0 0.3 0" rpy="0 0.4 -0.2"/><axis xyz="1 0 0"/>
  </joint>
  <joint name="bolt" type="fixed">
    <parent link="b"/><child link="c"/><origin xyz="0.2 0 0.1" rpy="0.1 0.2 0.3"/>
  </joint>
  <joint name="hinge" type="revolute">
    <parent link="c"/><child link="d"/>
    <origin xyz="0 0 0.25"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-2" upper="2" velocity="1.5" effort="5"/>
  </joint>
  <joint name="flange" type="fixed">
    <parent link="d"/><child link="e"/><origin xyz="0 0 0.1"/>
  </joint>
</robot>
"""


def test_urdf_with_prismatic_continuous_and_fixed_joints_matches_finite_differences() -> None:
    robot = qpik.Robot.from_urdf(MIXED_URDF)
    assert robot.joint_names == ("slide", "spin", "hinge")
    assert robot.frame_names == ("world", "a", "b", "c", "d", "e")
    assert robot.tip == "e"
    assert np.isinf(robot.q_min[1]) and robot.v_max[0] == pytest.approx(0.4)
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = rng.uniform(-0.5, 0.5, 3)
        for frame in robot.frame_names:
            np.testing.assert_allclose(
                robot.jacobian(q, frame), finite_difference_jacobian(robot, q, frame), atol=1e-6
            )


def test_prismatic_joint_translates_along_its_axis() -> None:
    robot = qpik.Robot.from_urdf(MIXED_URDF)
    delta = robot.fk(np.array([0.2, 0.0, 0.0]), "a")[:3, 3] - robot.fk(np.zeros(3), "a")[:3, 3]
    R0 = qpik.spatial.rot_x(0.3)
    np.testing.assert_allclose(delta, 0.2 * R0 @ np.array([0, 1, 1]) / np.sqrt(2), atol=1e-12)


def test_frames_before_a_joint_do_not_depend_on_it(builtin_robot: qpik.Robot) -> None:
    q = builtin_robot.q_neutral
    J = builtin_robot.jacobian(q, "link1")
    assert np.all(J[:, 1:] == 0.0)
    assert np.all(builtin_robot.jacobian(q, "base") == 0.0)


def test_integrate_is_an_euler_step(builtin_robot: qpik.Robot) -> None:
    q = builtin_robot.q_neutral
    qd = np.linspace(-1, 1, builtin_robot.n)
    np.testing.assert_allclose(builtin_robot.integrate(q, qd, 0.01), q + 0.01 * qd)


def test_integrate_gives_the_same_bits_on_every_path() -> None:
    """The extension function's step (arrays of the usual kind) and the checked Python
    path (anything else: lists, float32, strided views, big-endian, a numpy dt) agree bit
    for bit, and the answer is a new array."""
    robot = qpik.robots.panda()
    rng = np.random.default_rng(0)
    for _ in range(200):
        q, qd, dt = rng.normal(size=7), rng.normal(scale=3.0, size=7), float(rng.uniform(1e-4, 0.1))
        expected = qd * dt + q
        out = robot.integrate(q, qd, dt)
        assert np.array_equal(out, expected) and not np.shares_memory(out, q)
        strided = np.repeat(qd, 2)[::2]
        for args in ((list(q), qd, dt), (q, strided, dt), (q.astype(">f8"), qd, dt), (q, qd, np.float64(dt))):
            assert np.array_equal(robot.integrate(*args), expected)


def test_fk_returns_copies_not_views() -> None:
    robot = qpik.robots.ur5e()
    T1 = robot.fk(robot.q_neutral)
    robot.fk(np.zeros(6))
    np.testing.assert_allclose(T1, qpik.robots.ur5e().fk(robot.q_neutral))


def test_fk_jacobian_equals_separate_calls() -> None:
    robot = qpik.robots.panda()
    q = robot.q_neutral
    T, J = robot.fk_jacobian(q, "link4")
    np.testing.assert_array_equal(T, robot.fk(q, "link4"))
    np.testing.assert_array_equal(J, robot.jacobian(q, "link4"))


def test_accepts_lists_and_integer_arrays() -> None:
    robot = qpik.robots.planar_2link()
    np.testing.assert_allclose(robot.fk([0, 0])[:3, 3], [2.0, 0.0, 0.0])
    np.testing.assert_allclose(robot.fk(np.array([0, 0]))[:3, 3], [2.0, 0.0, 0.0])


def test_symbolic_point_jacobian_matches_finite_differences() -> None:
    import casadi as ca

    robot = qpik.robots.iiwa14()
    offset = [0.05, -0.02, 0.1]
    chain = robot.symbolic
    f = ca.Function("f", [chain.q], [chain.point("link5", offset), chain.jacobian("link5", offset)])
    q = robot.q_neutral + 0.1
    p0, J = (np.array(v) for v in f(q))
    h = 1e-6
    for i in range(robot.n):
        e = np.zeros(robot.n)
        e[i] = h
        column = (np.array(f(q + e)[0]) - np.array(f(q - e)[0])) / (2 * h)
        np.testing.assert_allclose(J[:3, i], column.ravel(), atol=1e-8)
    assert p0.shape == (3, 1)


def test_to_urdf_keeps_a_base_transform_and_prismatic_offsets() -> None:
    base = qpik.spatial.transform(qpik.spatial.rot_z(0.3), [0.1, 0.2, 0.5])
    robot = qpik.Robot.from_dh(
        [(0.3, 0.5, 0.1, 0.2), (0.2, -0.4, 0.05, 0.1, "prismatic", -0.1, 0.3)],
        base=base,
        tool=qpik.spatial.translation([0, 0, 0.05]),
    )
    reloaded = qpik.Robot.from_urdf(robot.to_urdf(), tip="tool")
    assert reloaded.frame_names[0] == "world"
    q = np.array([0.4, 0.1])
    for frame in robot.frame_names:
        np.testing.assert_allclose(reloaded.fk(q, frame), robot.fk(q, frame), atol=1e-12)
