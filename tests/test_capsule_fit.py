"""Bounding capsules of meshes (``qpik.collision.capsule_fit``, ``Robot.with_capsules``):
every vertex inside, and not much looser than the mesh's convex hull."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import qpik
from qpik.collision import Box, Capsule, Mesh, Obstacle
from qpik.collision.capsule_fit import CapsuleFit, capsule_around, fit_capsule
from qpik.collision.pairs import closed_form, collision_pairs


def _distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    axis = b - a
    s = np.clip((points - a) @ axis / max(float(axis @ axis), 1e-300), 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * axis), axis=1)


def _plain_recipe(points: np.ndarray) -> float:
    """The volume of the textbook fit: the principal axis through the centroid, the radius
    the largest distance from it, the ends pulled in as far as every point stays inside."""
    c = points.mean(axis=0)
    u = np.linalg.eigh((points - c).T @ (points - c))[1][:, -1]
    t = (points - c) @ u
    w2 = np.sum((points - c) ** 2, axis=1) - t**2
    r = np.sqrt(w2.max())
    h = np.sqrt(np.maximum(r**2 - w2, 0.0))
    length = max(np.max(t - h) - np.min(t + h), 0.0)
    return float(np.pi * r**2 * length + 4.0 / 3.0 * np.pi * r**3)


def _capsule_points(radius: float, length: float, count: int, rng: np.random.Generator) -> np.ndarray:
    """Points on the surface of a capsule along z."""
    d = rng.normal(size=(count, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    z = rng.uniform(-0.5 * length, 0.5 * length, count)
    side = np.column_stack((radius * d[:, :2] / np.linalg.norm(d[:, :2], axis=1, keepdims=True), z))
    caps = radius * d + np.column_stack((np.zeros((count, 2)), np.sign(d[:, 2]) * 0.5 * length))
    return np.vstack((side, caps))


def test_a_fit_holds_every_point_and_finds_a_capsule_it_is_given() -> None:
    rng = np.random.default_rng(0)
    R = qpik.spatial.so3_exp(np.array([0.3, -1.1, 0.7]))
    surface = _capsule_points(0.05, 0.3, 400, rng) @ R.T + np.array([0.1, -0.2, 0.3])
    fit = fit_capsule(surface)
    assert np.max(_distances(surface, fit.start, fit.end)) <= fit.radius + 1e-12
    assert fit.radius == pytest.approx(0.05, rel=0.01) and fit.length == pytest.approx(0.3, rel=0.02)
    assert abs(abs((fit.end - fit.start) @ R[:, 2]) / fit.length - 1.0) < 1e-3  # along the capsule's axis
    true_volume = CapsuleFit(np.zeros(3), np.array([0.0, 0.0, 0.3]), 0.05).volume
    assert fit.volume <= 1.02 * true_volume

    for points in (
        rng.normal(size=(300, 3)) * [0.3, 0.05, 0.02],  # an elongated cloud
        np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * [0.2, 0.1, 0.05],  # a box
        rng.uniform(-0.1, 0.1, (5, 3)),  # a few points
    ):
        fit = fit_capsule(points)
        assert np.max(_distances(points, fit.start, fit.end)) <= fit.radius + 1e-12
        assert fit.volume <= _plain_recipe(points) * (1 + 1e-9)
    with pytest.raises(qpik.InvalidInputError, match="m × 3"):
        fit_capsule(np.zeros((0, 3)))


def _robots_folder() -> Path:
    try:
        data = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (the dev extra)")
    return Path(str(data.locate_file("cmeel.prefix/share/example-robot-data/robots")))


@pytest.mark.parametrize(
    ("file", "tip", "loosest"),
    [
        ("ur_description/urdf/ur10_robot.urdf", "tool0", 4.5),
        ("panda_description/urdf/panda.urdf", "panda_hand", 3.0),
        ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector", 2.5),
    ],
)
def test_with_capsules_holds_every_vertex_of_a_real_arm_s_meshes(file: str, tip: str, loosest: float) -> None:
    """Each mesh becomes one capsule on the same frame that contains all its vertices; its
    volume against the mesh's convex hull is printed (``-s``) and bounded (for these arms
    1.3–4×; the UR10's squat base is the loosest), and never above the plain recipe's."""
    robot = qpik.Robot.from_urdf(_robots_folder() / file, tip=tip)
    capsules = robot.with_capsules()
    assert [g.name for g in capsules.geometry] == [g.name for g in robot.geometry]
    print(f"\n{Path(file).stem}: capsule / hull volume, plain recipe / hull")
    for mesh, capsule in zip(robot.geometry, capsules.geometry, strict=True):
        assert capsule.frame == mesh.frame
        if not isinstance(mesh.shape, Mesh):
            assert capsule is mesh  # primitives as they are
            continue
        assert isinstance(capsule.shape, Capsule)
        vertices = mesh.shape.vertices @ mesh.offset[:3, :3].T + mesh.offset[:3, 3]  # in the link's frame
        T, half = capsule.offset, 0.5 * capsule.shape.length
        a, b = T[:3, 3] - half * T[:3, 2], T[:3, 3] + half * T[:3, 2]
        assert np.max(_distances(vertices, a, b)) <= capsule.shape.radius + 1e-12
        r, length = capsule.shape.radius, capsule.shape.length
        ratio = (np.pi * r**2 * length + 4.0 / 3.0 * np.pi * r**3) / ConvexHull(vertices).volume
        plain = _plain_recipe(vertices) / ConvexHull(vertices).volume
        print(f"  {mesh.name:<24} {ratio:5.2f}  {plain:5.2f}")
        assert 1.0 < ratio <= loosest and ratio <= plain * (1 + 1e-9)


def test_a_capsule_model_from_the_urdf_has_closed_form_pairs_only() -> None:
    path = _robots_folder() / "ur_description/urdf/ur10_robot.urdf"
    robot = qpik.Robot.from_urdf(path, tip="ee_link", geometry="capsules")
    fitted = qpik.Robot.from_urdf(path, tip="ee_link").with_capsules()
    assert [(g.name, g.shape) for g in robot.geometry] == [(g.name, g.shape) for g in fitted.geometry]
    assert {type(g.shape) for g in robot.geometry} == {Capsule, Box}  # ee_link's box stays
    box = Obstacle(Box([0.2, 0.2, 0.2]), pose=qpik.spatial.translation(np.array([0.6, 0.0, 0.3])), name="box")
    round_pairs = [p for p in collision_pairs(robot, [box]) if isinstance(p.a.shape, Capsule)]
    assert round_pairs and all(closed_form(p) for p in round_pairs)  # no mesh pair left for fcl
    sphere = qpik.collision.LinkGeometry("s", "tool0", qpik.collision.Sphere(0.1))
    assert capsule_around(sphere) is sphere
