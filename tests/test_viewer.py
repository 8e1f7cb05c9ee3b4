"""qpik.viewer: the scene holds the arm where the controller puts it, the gizmo's pose is
the target, and the command line opens it (headless; viser serves, nobody looks)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik import tasks

viser = pytest.importorskip("viser")
from qpik.viewer import Viewer  # noqa: E402


def test_the_scene_follows_the_controller_and_the_gizmo() -> None:
    robot = qpik.robots.panda()
    box = qpik.collision.Obstacle(
        qpik.collision.Box([0.1, 0.1, 0.1]), qpik.spatial.translation([0.6, 0.3, 0.2])
    )
    viewer = Viewer(robot, [box], port=0)
    try:
        assert viewer.url.startswith("http://127.0.0.1:")
        start = robot.fk(robot.q_neutral)
        np.testing.assert_allclose(viewer.target, start, atol=1e-6)  # the gizmo starts at the hand
        goal = qpik.spatial.translation([0.05, 0.1, -0.1]) @ start
        viewer.set_target(goal)  # as a person's drag would
        np.testing.assert_allclose(viewer.target, goal, atol=1e-6)
        track = tasks.FrameTask(robot.tip)
        controller = qpik.Controller(robot, [track], [qc.JointPositionLimits(), qc.JointVelocityLimits()])
        seen = []

        def step(q: np.ndarray, target: np.ndarray, dt: float) -> np.ndarray:
            seen.append(target)
            track.set_target(target)
            return controller.step(q, dt)

        q = viewer.follow(step, rate=100.0, duration=1.0)
        assert len(seen) > 20 and np.allclose(seen[-1], goal, atol=1e-6)
        assert np.linalg.norm(robot.fk(q)[:3, 3] - goal[:3, 3]) < 1e-3  # the arm got there
        for item in robot.geometry:  # every link drawn where fk puts it
            np.testing.assert_allclose(
                viewer.link_poses()[item.name], robot.fk(q, item.frame) @ item.offset, atol=1e-6
            )
        score = viewer.show(q)
        J = robot.jacobian(q)
        assert score == pytest.approx(qpik.manipulability(J, "inverse_condition"))
    finally:
        viewer.close()


def test_qpik_view_runs_headless_and_names_bad_arguments() -> None:
    run = subprocess.run(
        [sys.executable, "-m", "qpik.cli", "view", "ur5e", "--seconds", "1", "--port", "0"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0 and "qpik view: ur5e at http://127.0.0.1:" in run.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "qpik.cli", "view", "panda", "--seconds", "-1"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and bad.stderr.strip().startswith("qpik: --seconds must be > 0")


def test_a_robot_without_geometry_is_drawn_as_capsules_between_its_frames() -> None:
    bare = qpik.Robot.from_urdf(qpik.robots.ur5e().to_urdf(), geometry=False)
    assert not bare.geometry
    viewer = Viewer(bare, port=0)
    try:
        assert len(viewer.drawn) >= 4
        q = bare.q_neutral + 0.2
        viewer.show(q)
        for item in viewer.drawn:
            np.testing.assert_allclose(
                viewer.link_poses()[item.name], bare.fk(q, item.frame) @ item.offset, atol=1e-6
            )
    finally:
        viewer.close()
