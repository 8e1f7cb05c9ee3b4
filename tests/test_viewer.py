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
        # every link drawn where fk puts it, to viser's own resolution: a handle keeps its old
        # pose when the new one is np.allclose to it (rtol 1e-5), so an arm still closing in
        # by µrad a step is drawn up to ~1e-5 behind
        for item in robot.geometry:
            np.testing.assert_allclose(
                viewer.link_poses()[item.name], robot.fk(q, item.frame) @ item.offset, atol=5e-5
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


def test_a_urdf_with_visual_meshes_is_drawn_from_them(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """``<visual>`` meshes are drawn as their own triangles (here a tetrahedron fanned from
    an inner point, which a convex hull would drop), on the link they belong to."""
    import xml.etree.ElementTree as ET

    pytest.importorskip("trimesh")
    from qpik.viewer import visual_shapes

    points = ["0 0 0", "0.1 0 0", "0 0.1 0", "0 0 0.1", "0.02 0.02 0.02"]
    faces = ["1 2 5", "1 5 4", "2 3 5", "3 4 5", "1 4 3", "1 3 2"]
    (tmp_path / "part.obj").write_text(
        "".join(f"v {p}\n" for p in points) + "".join(f"f {f}\n" for f in faces)
    )
    root = ET.fromstring(qpik.robots.ur5e().to_urdf())
    link = next(x for x in root.iter("link") if x.get("name") == "link3")
    visual = ET.SubElement(link, "visual", name="part")
    ET.SubElement(ET.SubElement(visual, "geometry"), "mesh", filename="part.obj")
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(ET.tostring(root, encoding="unicode"))
    robot = qpik.Robot.from_urdf(urdf)
    shapes = visual_shapes(urdf, robot)
    assert [(s.name, s.frame) for s in shapes] == [("part", "link3")] and len(shapes[0].shape.vertices) == 5
    viewer = Viewer(robot, port=0, shapes=shapes)
    try:
        assert [item.name for item in viewer.drawn] == ["part"]
        q = robot.q_neutral + 0.3
        viewer.show(q)
        np.testing.assert_allclose(viewer.link_poses()["part"], robot.fk(q, "link3"), atol=1e-6)
    finally:
        viewer.close()
    run = subprocess.run(
        [sys.executable, "-m", "qpik.cli", "view", str(urdf), "--seconds", "0.5", "--port", "0"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
