"""The compiled convex distances (GJK and EPA in C) against coal and closed forms, their
rows against central differences, and a real arm's meshes holding the distance."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import qpik
from qpik.collision import Box, Capsule, Cylinder, HalfSpace, Obstacle, Sphere
from qpik.collision import distance as closed_distance
from qpik.collision.convex import contact_function, shape_data
from qpik.collision.mesh import Mesh
from qpik.collision.shapes import Shape
from qpik.constraints import CollisionAvoidance, JointPositionLimits, JointVelocityLimits
from qpik.spatial import random_transform
from tests.conftest import requires_compiler
from tests.referee import coal, coal_distance

pytestmark = [requires_compiler, pytest.mark.skipif(coal is None, reason="coal (the referee) is missing")]


def _share() -> Path | None:
    """example-robot-data's share folder (a test dependency), if installed."""
    for entry in map(Path, sys.path):
        candidate = entry / "cmeel.prefix" / "share"
        if (candidate / "example-robot-data").is_dir():
            return candidate
    return None


SHARE = _share()
UR10 = None if SHARE is None else SHARE / "example-robot-data/robots/ur_description/urdf/ur10_robot.urdf"
needs_ur10 = pytest.mark.skipif(UR10 is None, reason="example-robot-data is not installed")


def _random_hull(seed: int) -> Mesh:
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(60, 3)) * [0.06, 0.03, 0.1]
    return Mesh(points, np.zeros((0, 3), dtype=int))


def _compiled(a: Shape, T_a: np.ndarray, b: Shape, T_b: np.ndarray) -> tuple[float, np.ndarray, ...]:
    function = contact_function(a, b)
    assert function is not None
    d, p_a, p_b, n = (np.array(x).ravel() for x in function(shape_data(a), T_a, shape_data(b), T_b))
    return float(d[0]), p_a, p_b, n


HULL, OTHER_HULL = _random_hull(0), _random_hull(1)
SHAPES: dict[str, Shape] = {
    "hull": HULL,
    "other hull": OTHER_HULL,
    "sphere": Sphere(0.04),
    "capsule": Capsule(0.03, 0.15),
    "cylinder": Cylinder(0.05, 0.2),
    "box": Box([0.08, 0.12, 0.1]),
}
KINDS = [
    ("hull", "other hull"),
    ("hull", "sphere"),
    ("capsule", "hull"),
    ("hull", "box"),
    ("hull", "cylinder"),
    ("cylinder", "cylinder"),
    ("box", "cylinder"),
    ("cylinder", "capsule"),
    ("box", "box"),
]


@pytest.mark.parametrize(("name_a", "name_b"), KINDS)
def test_separated_shapes_match_coal(name_a: str, name_b: str) -> None:
    """Distance to 1e-6 of coal's (GJK at 1e-10), witness points on the line of the normal
    that many metres apart, for shapes apart at random poses."""
    a, b = SHAPES[name_a], SHAPES[name_b]
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(300):
        T_a, T_b = random_transform(rng, 0.12), random_transform(rng, 0.12)
        reference = coal_distance(a, T_a, b, T_b)
        if reference <= 1e-4:
            continue
        d, p_a, p_b, n = _compiled(a, T_a, b, T_b)
        assert abs(d - reference) < 1e-6
        np.testing.assert_allclose(p_b - p_a, d * n, atol=1e-6)
        assert abs(np.linalg.norm(n) - 1.0) < 1e-12
        checked += 1
    assert checked > 60


@pytest.mark.parametrize(("name_a", "name_b"), [k for k in KINDS if "cylinder" not in k])
def test_overlapping_polytopes_match_coal(name_a: str, name_b: str) -> None:
    """In penetration (EPA): the depth of coal's EPA to 1e-6 for polytope cores (hulls, boxes,
    points, segments), and the witness points one depth apart along the normal."""
    a, b = SHAPES[name_a], SHAPES[name_b]
    rng = np.random.default_rng(8)
    checked = 0
    for _ in range(300):
        T_a, T_b = random_transform(rng, 0.04), random_transform(rng, 0.04)
        reference = coal_distance(a, T_a, b, T_b)
        if reference >= -1e-4:
            continue
        d, p_a, p_b, n = _compiled(a, T_a, b, T_b)
        assert abs(d - reference) < 1e-6
        np.testing.assert_allclose(p_b - p_a, d * n, atol=1e-6)
        checked += 1
    assert checked > 50


def test_a_point_in_a_cylinder_is_as_deep_as_its_nearest_face() -> None:
    """EPA on a curved core: a ball's centre inside or outside a cylinder against the
    exact signed distance (to 1e-9 outside, 0.5 mm inside, where EPA's polytope only
    approaches the round side)."""
    ball, rod = Sphere(0.03), Cylinder(0.05, 0.3)
    rng = np.random.default_rng(9)
    inside_errors = []
    for _ in range(1500):
        T_rod, T_ball = random_transform(rng, 0.0), np.eye(4)
        T_ball[:3, 3] = rng.normal(size=3) * 0.08
        x, y, z = np.linalg.solve(T_rod, T_ball[:, 3])[:3]
        radial, half = np.hypot(x, y), 0.15
        if radial <= 0.05 and abs(z) <= half:
            exact = -min(0.05 - radial, half - abs(z)) - 0.03
        else:
            exact = np.hypot(max(radial - 0.05, 0.0), max(abs(z) - half, 0.0)) - 0.03
        for d in (_compiled(ball, T_ball, rod, T_rod)[0], _compiled(rod, T_rod, ball, T_ball)[0]):
            if radial <= 0.05 and abs(z) <= half:
                inside_errors.append(abs(d - exact))
            else:
                assert abs(d - exact) < 1e-9
    assert len(inside_errors) > 200
    assert max(inside_errors) < 5e-4
    assert np.median(inside_errors) < 1e-9


def test_a_half_space_against_a_hull_and_a_cylinder_is_their_lowest_point() -> None:
    rng = np.random.default_rng(10)
    rod = Cylinder(0.05, 0.2)
    for _ in range(100):
        T_plane, T = random_transform(rng, 0.1), random_transform(rng, 0.1)
        normal, origin = T_plane[:3, 2], T_plane[:3, 3]
        world = HULL.vertices @ T[:3, :3].T + T[:3, 3]
        d = _compiled(HalfSpace(), T_plane, HULL, T)[0]
        assert abs(d - np.min((world - origin) @ normal)) < 1e-12
        d_swapped, _, _, n = _compiled(HULL, T, HalfSpace(), T_plane)
        assert abs(d_swapped - d) < 1e-12
        np.testing.assert_allclose(n, -normal, atol=1e-12)
        axis = T[:3, 2]
        along = abs(normal @ axis)
        lowest = normal @ (T[:3, 3] - origin) - 0.1 * along - 0.05 * np.sqrt(max(1 - along**2, 0.0))
        assert abs(_compiled(HalfSpace(), T_plane, rod, T)[0] - lowest) < 1e-12


def test_box_pairs_agree_with_the_closed_form_of_a_sphere_in_them() -> None:
    """Box–sphere through GJK/EPA equals the closed form (separated and overlapping)."""
    rng = np.random.default_rng(11)
    box, ball = SHAPES["box"], SHAPES["sphere"]
    for _ in range(300):
        T_box, T_ball = random_transform(rng, 0.05), random_transform(rng, 0.08)
        exact = closed_distance(box, T_box, ball, T_ball).distance
        assert abs(_compiled(box, T_box, ball, T_ball)[0] - exact) < 1e-9


def _ur10() -> qpik.Robot:
    assert UR10 is not None and SHARE is not None
    return qpik.Robot.from_urdf(UR10, tip="tool0", package_dirs=[SHARE])


@needs_ur10
def test_mesh_rows_are_the_gradient_of_coal_distances() -> None:
    """Every mesh row in range is the central difference (coal's distances at the poses of
    the arm's links) of its pair's distance, scaled to unit length."""
    robot = _ur10()
    box = Obstacle(Box([0.2, 0.4, 0.3]), qpik.spatial.translation(np.array([0.6, 0.0, 0.3])), name="box")
    avoid = CollisionAvoidance([box], min_distance=0.0, influence_distance=0.6)
    controller = qpik.Controller(robot, [qpik.tasks.PostureTask(robot.q_neutral)], [avoid])
    pairs = avoid.pairs(robot)
    assert all(isinstance(p.a.shape, Mesh) for p in pairs)

    def referee(q: np.ndarray) -> np.ndarray:
        values = []
        for p in pairs:
            T_a = robot.fk(q, p.a.frame) @ p.a.offset
            T_b = p.b.pose if isinstance(p.b, Obstacle) else robot.fk(q, p.b.frame) @ p.b.offset
            values.append(coal_distance(p.a.shape, T_a, p.b.shape, T_b))
        return np.array(values)

    rng = np.random.default_rng(12)
    checked, h = 0, 1e-6
    for _ in range(4):
        q = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0]) + rng.normal(scale=0.3, size=6)
        controller.problem.q[...] = q
        controller.problem.dt[0] = 0.005
        controller.problem.trigger()
        out = controller.problem.function.outputs
        C, l = out["C"], out["l"][:, 0]
        gradient = np.column_stack([(referee(q + e) - referee(q - e)) / (2 * h) for e in h * np.eye(6)])
        on = np.isfinite(l)
        size = np.linalg.norm(gradient, axis=1, keepdims=True)
        smooth = np.all(np.abs(C * size - gradient) < 1e-3, axis=1)  # away from a hull's kinks
        assert np.mean(smooth[on]) > 0.8
        np.testing.assert_allclose((C * size)[on & smooth], gradient[on & smooth], atol=1e-5)
        checked += int(np.sum(on & smooth))
    assert checked > 20


@needs_ur10
def test_the_ur10_meshes_sweep_through_a_box_and_hold_the_distance() -> None:
    """The UR10's convex collision meshes, a box on the hand's path and self-collision:
    coal's distance at every step stays above min_distance − 0.1 mm."""
    robot = _ur10()
    q = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    hand = robot.fk(q)[:3, 3]
    box = Obstacle(
        Box([0.1, 0.5, 0.1]), qpik.spatial.translation(hand + np.array([0.0, 0.25, -0.1])), name="box"
    )
    margin = 0.01
    avoid = CollisionAvoidance([box], self_collision=True, min_distance=margin)
    task = qpik.tasks.FrameTask("tool0", position_weight=1.0, orientation_weight=0.1)
    controller = qpik.Controller(
        robot,
        [task, qpik.tasks.PostureTask(q, weight=1e-3)],
        [JointPositionLimits(), JointVelocityLimits(), avoid],
    )
    pairs = avoid.pairs(robot)
    start = robot.fk(q)
    dt, closest = 0.005, np.inf
    for k in range(1200):
        target = start.copy()
        target[:3, 3] += [0.0, 0.25 * np.sin(2.0 * k * dt), -0.15 + 0.15 * np.cos(2.0 * k * dt)]
        task.set_target(target)
        q = robot.integrate(q, controller.step(q, dt), dt)
        for p in pairs:
            T_a = robot.fk(q, p.a.frame) @ p.a.offset
            T_b = p.b.pose if isinstance(p.b, Obstacle) else robot.fk(q, p.b.frame) @ p.b.offset
            closest = min(closest, coal_distance(p.a.shape, T_a, p.b.shape, T_b))
    assert closest >= margin - 1e-4
    assert closest < margin + 5e-3  # the sweep presses on the box


@pytest.mark.parametrize(("name_a", "name_b"), [*KINDS, ("box", "hull"), ("sphere", "cylinder")])
def test_the_screening_bound_of_meshes_and_cylinders_never_exceeds_the_distance(
    name_a: str, name_b: str
) -> None:
    """The bound that screens a pair (bounding capsules of meshes and cylinders, a box
    itself) is at most coal's distance at random poses (at most 0 where they overlap: a
    pair is screened against a positive influence distance)."""
    import casadi as ca

    from qpik.collision.screening import _lower_bound

    a, b = SHAPES[name_a], SHAPES[name_b]
    T_a, T_b = ca.SX.sym("T_a", 4, 4), ca.SX.sym("T_b", 4, 4)
    bound = ca.Function("bound", [T_a, T_b], [_lower_bound(a, T_a, b, T_b)])
    rng = np.random.default_rng(13)
    tight = 0
    for _ in range(300):
        P_a, P_b = random_transform(rng, 0.2), random_transform(rng, 0.2)
        value, reference = float(bound(P_a, P_b)), coal_distance(a, P_a, b, P_b)
        assert value <= max(reference, 0.0) + 1e-9
        tight += reference > 0.02 and value > 0.5 * reference
    assert tight > 30  # and it is not vacuous
