"""Closed-form signed distances: hand cases, python-fcl, and an independent reference."""

from __future__ import annotations

import fcl
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import qpik
from qpik import spatial
from qpik.collision import Box, Capsule, Cylinder, HalfSpace, Obstacle, Sphere, distance


def _pose(rng: np.random.Generator, spread: float = 0.6) -> np.ndarray:
    return spatial.transform(spatial.so3_exp(rng.normal(size=3)), rng.normal(size=3) * spread)


def _fcl(shape: qpik.collision.Shape) -> fcl.CollisionGeometry:
    if isinstance(shape, Sphere):
        return fcl.Sphere(shape.radius)
    if isinstance(shape, Capsule):
        return fcl.Capsule(shape.radius, shape.length)
    assert isinstance(shape, Box)
    return fcl.Box(*shape.size)


def _fcl_distance(a, T_a, b, T_b):
    objects = [
        fcl.CollisionObject(_fcl(s), fcl.Transform(T[:3, :3], T[:3, 3])) for s, T in ((a, T_a), (b, T_b))
    ]
    result = fcl.DistanceResult()
    d = fcl.distance(*objects, fcl.DistanceRequest(enable_nearest_points=True), result)
    return d, result.nearest_points


def test_hand_computed_cases() -> None:
    x = spatial.translation
    assert distance(Sphere(0.2), x([0, 0, 0]), Sphere(0.3), x([1, 0, 0])).distance == pytest.approx(0.5)
    overlap = distance(Sphere(0.2), x([0, 0, 0]), Sphere(0.3), x([0.3, 0, 0]))
    assert overlap.distance == pytest.approx(-0.2)  # signed: minus the depth
    np.testing.assert_allclose(overlap.normal, [1, 0, 0])
    parallel = distance(Capsule(0.1, 0.4), x([0, 0, 0]), Capsule(0.1, 1.0), x([0.5, 0, 0.1]))
    assert parallel.distance == pytest.approx(0.3)
    along_x = spatial.transform(spatial.rot_y(np.pi / 2), [0.0, 0.0, 0.0])
    along_y = spatial.transform(spatial.rot_x(np.pi / 2), [0.1, 0.0, 0.3])  # crossing 0.3 above
    c = distance(Capsule(0.05, 1.0), along_x, Capsule(0.1, 1.0), along_y)
    assert c.distance == pytest.approx(0.3 - 0.05 - 0.1)
    np.testing.assert_allclose(c.point_a, [0.1, 0, 0.05], atol=1e-12)
    np.testing.assert_allclose(c.point_b, [0.1, 0, 0.2], atol=1e-12)
    box = Box([0.4, 0.2, 0.2])  # half extents 0.2, 0.1, 0.1
    assert distance(box, np.eye(4), Sphere(0.05), x([0.5, 0, 0])).distance == pytest.approx(0.25)  # face
    assert distance(box, np.eye(4), Sphere(0.05), x([0.5, 0.4, 0])).distance == pytest.approx(
        np.hypot(0.3, 0.3) - 0.05
    )
    corner = distance(box, np.eye(4), Sphere(0.05), x([0.3, 0.2, 0.2]))
    assert corner.distance == pytest.approx(np.sqrt(3 * 0.1**2) - 0.05)
    np.testing.assert_allclose(corner.point_a, [0.2, 0.1, 0.1])
    inside = distance(box, np.eye(4), Sphere(0.05), x([0.15, 0.0, 0.02]))
    assert inside.distance == pytest.approx(-0.05 - 0.05)  # 5 cm from the +x face, less the radius
    np.testing.assert_allclose(inside.normal, [1, 0, 0])
    floor = spatial.translation([0, 0, -0.1])
    assert distance(HalfSpace(), floor, Sphere(0.05), x([0, 0, 0.2])).distance == pytest.approx(0.25)
    tilted = spatial.transform(spatial.rot_y(np.pi / 2), [0, 0, 0.3])  # axis along x, 0.3 up
    assert distance(Capsule(0.05, 1.0), tilted, HalfSpace(), floor).distance == pytest.approx(0.35)
    rotated = spatial.transform(spatial.rot_z(np.pi / 4), [0, 0, 0.5])
    assert distance(HalfSpace(), floor, box, rotated).distance == pytest.approx(0.5)


@pytest.mark.parametrize(
    "a, b",
    [
        (Sphere(0.1), Sphere(0.2)),
        (Sphere(0.1), Capsule(0.05, 0.4)),
        (Capsule(0.07, 0.3), Capsule(0.05, 0.5)),
        (Box([0.3, 0.2, 0.1]), Sphere(0.08)),
    ],
    ids=["sphere-sphere", "sphere-capsule", "capsule-capsule", "box-sphere"],
)
def test_distances_and_witness_points_match_fcl(a, b) -> None:
    rng = np.random.default_rng(0)
    compared = 0
    for _ in range(200):
        T_a, T_b = _pose(rng), _pose(rng)
        ours = distance(a, T_a, b, T_b)
        if ours.distance <= 1e-3:  # fcl's default mode is unsigned
            continue
        d, (p_a, p_b) = _fcl_distance(a, T_a, b, T_b)
        assert ours.distance == pytest.approx(d, abs=1e-6)
        np.testing.assert_allclose(ours.point_a, p_a, atol=1e-6)
        np.testing.assert_allclose(ours.point_b, p_b, atol=1e-6)
        np.testing.assert_allclose(ours.point_b - ours.point_a, ours.distance * ours.normal, atol=1e-9)
        compared += 1
    assert compared > 100


def _box_capsule_reference(box: Box, T_box: np.ndarray, capsule: Capsule, T: np.ndarray) -> float:
    """Independent: minimise the exact point–box distance along the capsule's segment."""
    half = box.half
    ends = [T[:3, 3] + s * 0.5 * capsule.length * T[:3, 2] for s in (-1, 1)]
    R, o = T_box[:3, :3], T_box[:3, 3]

    def signed(t: float) -> float:
        x = R.T @ (ends[0] + t * (ends[1] - ends[0]) - o)
        outside = np.linalg.norm(x - np.clip(x, -half, half))
        return outside if outside > 0 else -np.min(half - np.abs(x))

    grid = np.linspace(0, 1, 501)
    k = int(np.argmin([signed(t) for t in grid]))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    best = minimize_scalar(signed, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    return min(best.fun, signed(0.0), signed(1.0)) - capsule.radius


def test_box_capsule_is_exact_outside_and_in_penetration() -> None:
    rng = np.random.default_rng(1)
    box, capsule = Box([0.3, 0.2, 0.15]), Capsule(0.05, 0.4)
    worst_fcl, inside = 0.0, 0
    for _ in range(150):
        T_box, T = _pose(rng, 0.2), _pose(rng, 0.2)
        ours = distance(box, T_box, capsule, T)
        assert ours.distance == pytest.approx(_box_capsule_reference(box, T_box, capsule, T), abs=1e-6)
        if ours.distance > 1e-3:
            d, _ = _fcl_distance(box, T_box, capsule, T)
            worst_fcl = max(worst_fcl, abs(d - ours.distance))
        inside += ours.distance < 0
    assert inside > 15  # penetrating poses were checked too
    assert worst_fcl < 2e-4  # python-fcl's own capsule-box is approximate (GJK)


def test_distance_grows_along_the_normal() -> None:
    # the property the collision rows rely on: d(distance)/d(moving b) = normal
    rng = np.random.default_rng(2)
    pairs = [
        (Capsule(0.05, 0.3), Capsule(0.04, 0.2)),
        (Box([0.3, 0.2, 0.1]), Capsule(0.05, 0.3)),
        (HalfSpace(), Capsule(0.05, 0.3)),
    ]
    for a, b in pairs:
        for _ in range(20):
            T_a, T_b = _pose(rng), _pose(rng)
            d = distance(a, T_a, b, T_b)
            h = 1e-6
            for axis in range(3):
                step = np.zeros(3)
                step[axis] = h
                plus = distance(a, T_a, b, spatial.translation(step) @ T_b).distance
                minus = distance(a, T_a, b, spatial.translation(-step) @ T_b).distance
                assert (plus - minus) / (2 * h) == pytest.approx(d.normal[axis], abs=1e-5)


def test_bad_input_is_named() -> None:
    with pytest.raises(qpik.InvalidInputError, match="radius must be > 0"):
        Sphere(-0.1)
    with pytest.raises(qpik.InvalidInputError, match="length must be > 0"):
        Capsule(0.1, 0.0)
    with pytest.raises(qpik.InvalidInputError, match="size must be three edge lengths > 0"):
        Box([0.1, 0.0, 0.2])
    with pytest.raises(qpik.InvalidInputError, match="NaN or inf"):
        Obstacle(Sphere(0.1), pose=np.full((4, 4), np.nan))
    with pytest.raises(qpik.InvalidInputError, match="pose_b"):
        distance(Sphere(0.1), np.eye(4), Sphere(0.1), np.ones((4, 4)))
    with pytest.raises(qpik.InvalidInputError, match="no closed-form distance between a Box and a Box"):
        distance(Box([1, 1, 1]), np.eye(4), Box([1, 1, 1]), np.eye(4))
    with pytest.raises(qpik.InvalidInputError, match="Cylinder"):
        distance(Cylinder(0.1, 0.2), np.eye(4), Sphere(0.1), np.eye(4))


def test_an_obstacle_holds_its_pose_as_parameters() -> None:
    box = Obstacle(Box([0.2, 0.2, 0.2]), pose=spatial.translation([0.5, 0, 0.3]), name="crate")
    assert set(box.parameters) == {"pose", "twist"}
    box.set_pose(spatial.translation([0.6, 0, 0.3]), twist=[0, 0.3, 0, 0, 0, 0])
    np.testing.assert_allclose(box.pose[:3, 3], [0.6, 0, 0.3])
    np.testing.assert_allclose(box.twist[:3], [0, 0.3, 0])
    assert repr(box).startswith("Obstacle(Box(size=(0.2, 0.2, 0.2)), name='crate'")
