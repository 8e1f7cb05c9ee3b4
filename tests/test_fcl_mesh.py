"""Non-convex meshes (python-fcl BVHs) as qpik reads them, against coal: the distance and
the witness point on each shape in the world frame, in the order the shapes are given, for
every kind of pair and both objects moved and rotated (python-fcl reports a BVH's points
swapped, or in the objects' own frames, depending on the pair: qpik.collision.mesh); then
the arm held off a mesh obstacle by the rows built from those points, which pushed it
into the mesh while the points were misread."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import qpik
from qpik.collision import Box, Capsule, Cylinder, HalfSpace, Mesh, Obstacle, Sphere
from qpik.collision.mesh import mesh_distance
from qpik.collision.pairs import placed
from qpik.collision.shapes import Shape
from qpik.constraints import (
    CollisionAvoidance,
    JointAccelerationLimits,
    JointPositionLimits,
    JointVelocityLimits,
)
from qpik.spatial import translation
from tests.referee import coal, coal_shape

pytestmark = pytest.mark.skipif(coal is None, reason="needs coal (the referee)")

_CORNERS = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
_FACES = np.array(
    [
        (0, 2, 3), (0, 3, 1), (4, 5, 7), (4, 7, 6), (0, 1, 5), (0, 5, 4),
        (2, 6, 7), (2, 7, 3), (0, 4, 6), (0, 6, 2), (1, 3, 7), (1, 7, 5),
    ]
)  # fmt: skip


def blocks(*blocks: tuple[tuple[float, float, float], tuple[float, float, float]]) -> Mesh:
    """Boxes (size, centre) as one triangle mesh, kept as triangles (a python-fcl BVH)."""
    vertices = np.vstack([_CORNERS * size + centre for size, centre in blocks])
    faces = np.vstack([_FACES + 8 * k for k in range(len(blocks))])
    return Mesh(vertices, faces, convex=False)


# an L of two blocks (its hull is not it) and a single block
L_SHAPE = blocks(((0.2, 0.1, 0.1), (0.0, 0.0, 0.0)), ((0.1, 0.1, 0.25), (0.05, 0.0, 0.175)))
BLOCK = blocks(((0.12, 0.3, 0.2), (0.01, -0.02, 0.03)))
_GEOMETRY: dict[int, Any] = {}


def _coal_geometry(shape: Shape) -> Any:
    """coal's geometry: a non-convex mesh as coal's BVH of the same triangles (the referee's
    :func:`~tests.referee.coal_shape` holds a mesh's hull), anything else the referee's."""
    if not (isinstance(shape, Mesh) and not shape.convex):
        return coal_shape(shape)
    if id(shape) not in _GEOMETRY:
        bvh = coal.BVHModelOBBRSS()
        bvh.beginModel(len(shape.faces), len(shape.vertices))
        bvh.addVertices(shape.vertices)
        bvh.addTriangles(shape.faces)
        bvh.endModel()
        _GEOMETRY[id(shape)] = bvh
    return _GEOMETRY[id(shape)]


def coal_contact(
    a: Shape, T_a: np.ndarray, b: Shape, T_b: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """coal's distance and world witness points of two shapes at world poses."""
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    request.gjk_tolerance = 1e-10
    coal.distance(
        _coal_geometry(a),
        coal.Transform3s(T_a[:3, :3], T_a[:3, 3]),
        _coal_geometry(b),
        coal.Transform3s(T_b[:3, :3], T_b[:3, 3]),
        request,
        result,
    )
    return (
        float(result.min_distance),
        np.array(result.getNearestPoint1()),
        np.array(result.getNearestPoint2()),
    )


def _pose(rng: np.random.Generator, centre: np.ndarray) -> np.ndarray:
    """A random rotation about a point near ``centre``."""
    axis = rng.standard_normal(3)
    T = qpik.spatial.translation(centre + 0.2 * rng.standard_normal(3))
    T[:3, :3] = qpik.spatial.so3_exp(axis / np.linalg.norm(axis) * rng.uniform(0.3, np.pi))
    return T


SHAPES: dict[str, Shape] = {
    "L": L_SHAPE,
    "block": BLOCK,
    "sphere": Sphere(0.05),
    "box": Box([0.1, 0.2, 0.15]),
    "capsule": Capsule(0.04, 0.2),
    "cylinder": Cylinder(0.04, 0.2),
    "hull": Mesh(_CORNERS * [0.1, 0.15, 0.2], _FACES),
}
_PAIRS = [("L", other) for other in SHAPES if other != "L"] + [
    (other, "L") for other in SHAPES if other != "L"
]
_GJK = {"capsule", "cylinder", "hull"}  # fcl's GJK: witness points to ~0.3 mm on nearly parallel faces


@pytest.mark.parametrize(("first", "second"), _PAIRS)
def test_witness_points_and_distance_are_coals(first: str, second: str) -> None:
    """Both shapes rotated and moved at random, 0.1-0.8 m apart: fcl's distance to 1e-5 m
    (GJK) and each witness point on its own shape, in the world frame, where coal has it
    (1 µm; 1 mm where fcl's GJK decides), and the normal from the first to the second."""
    a, b = SHAPES[first], SHAPES[second]
    rng = np.random.default_rng(sum(map(ord, first + second)))
    tolerance = 1e-3 if {first, second} & _GJK else 1e-6
    compared = 0
    for _ in range(40):
        T_a = _pose(rng, np.zeros(3))
        away = rng.standard_normal(3)
        T_b = _pose(rng, rng.uniform(0.3, 0.8) * away / np.linalg.norm(away))
        d_ref, r_a, r_b = coal_contact(a, T_a, b, T_b)
        if d_ref < 0.01:
            continue
        d, p_a, p_b = mesh_distance(a, T_a, b, T_b)
        assert abs(d - d_ref) < 1e-5, (d, d_ref)
        np.testing.assert_allclose(p_a, r_a, atol=tolerance)
        np.testing.assert_allclose(p_b, r_b, atol=tolerance)
        assert (p_b - p_a) @ (r_b - r_a) / d / d_ref > 0.999
        compared += 1
    assert compared > 20


@pytest.mark.parametrize("other", ["L", "cylinder", "hull", "sphere", "capsule", "box"])
@pytest.mark.parametrize("half_first", [True, False])
def test_a_half_space_pair_is_its_lowest_point(other: str, half_first: bool) -> None:
    """A half-space against a non-convex mesh (and, where no compiler is found, a cylinder
    or a convex mesh: python-fcl's other half-space pairs; the primitives qpik measures in
    closed form), which python-fcl cannot measure (it ends the process): coal's distance
    and points, contact at 0."""
    floor, shape = HalfSpace(), SHAPES[other]
    rng = np.random.default_rng(7)
    compared = 0
    for _ in range(30):
        T_h = _pose(rng, np.zeros(3))
        T_s = _pose(rng, T_h[:3, 3] + rng.uniform(0.0, 0.4) * T_h[:3, 2])
        pair = (floor, T_h, shape, T_s) if half_first else (shape, T_s, floor, T_h)
        d, p_a, p_b = mesh_distance(*pair)
        d_ref, r_a, r_b = coal_contact(*pair)
        if d_ref <= 0.0:
            assert d == 0.0
            continue
        assert abs(d - d_ref) < 1e-6
        np.testing.assert_allclose(p_a, r_a, atol=1e-6)
        np.testing.assert_allclose(p_b, r_b, atol=1e-6)
        compared += 1
    assert compared > 10
    with pytest.raises(qpik.InvalidInputError, match="two half-spaces"):
        mesh_distance(floor, np.eye(4), floor, np.eye(4))


def test_the_panda_reads_a_mesh_obstacles_normal_as_coal() -> None:
    """qpik.collision.distances on the Panda beside a non-convex mesh: each pair's distance,
    points and normal (link to mesh) as coal's."""
    robot = qpik.robots.panda()
    hand = robot.fk(robot.q_neutral)[:3, 3]
    pose = translation(hand + np.array([0.17, 0.0, 0.0]))
    pose[:3, :3] = qpik.spatial.so3_exp(np.array([0.1, 0.2, 0.3]))
    obstacle = Obstacle(L_SHAPE, pose=pose, name="L")
    pairs = CollisionAvoidance([obstacle], self_collision=False).pairs(robot)
    records = {f"{r.a}–{r.b}": r for r in qpik.collision.distances(robot, robot.q_neutral, [obstacle], False)}
    near = 0
    for pair in pairs:
        T_a = robot.fk(robot.q_neutral, pair.a.frame) @ pair.a.offset
        d_ref, r_a, r_b = coal_contact(pair.a.shape, T_a, L_SHAPE, pose)
        record = records[pair.name]
        assert abs(record.distance - d_ref) < 1e-5
        assert record.normal @ (r_b - r_a) / d_ref > 0.999, (pair.name, record.normal)
        near += d_ref < 0.1
    assert near >= 2


def _pushed(on_infeasible: str, acceleration: float | None, steps: int = 200) -> tuple[float, int]:
    """The Panda's hand driven 0.1 m into an L-shaped mesh obstacle beside it: the least coal
    distance over the run (m) and the relaxed steps."""
    robot = qpik.robots.panda()
    hand = robot.fk(robot.q_neutral)[:3, 3]
    obstacle = Obstacle(L_SHAPE, pose=translation(hand + np.array([0.2, 0.0, -0.05])), name="L")
    avoid = CollisionAvoidance(
        [obstacle], self_collision=False, min_distance=0.01, on_infeasible=on_infeasible
    )
    limits = [JointPositionLimits(), JointVelocityLimits()]
    limits += [JointAccelerationLimits(acceleration)] if acceleration else []
    track = qpik.tasks.FrameTask(position_weight=1.0, orientation_weight=0.5)
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3, priority=1)
    controller = qpik.Controller(robot, [track, posture], [*limits, avoid], on_infeasible=on_infeasible)
    target = robot.fk(robot.q_neutral)
    target[:3, 3] = obstacle.pose[:3, 3] + np.array([0.0, 0.0, 0.05])
    track.set_target(target)
    q, least, relaxed = robot.q_neutral.copy(), np.inf, 0
    for _ in range(steps):
        q = robot.integrate(q, controller.step(q, 0.01), 0.01)
        relaxed += bool(controller.last.relaxed)
        for pair in avoid.pairs(robot):
            least = min(
                least,
                coal_contact(pair.a.shape, robot.fk(q, pair.a.frame) @ pair.a.offset, L_SHAPE, obstacle.pose)[
                    0
                ],
            )
    return least, relaxed


@pytest.mark.parametrize("acceleration", [None, 2.0])
@pytest.mark.parametrize("on_infeasible", ["raise", "relax"])
def test_the_arm_pushed_at_a_mesh_holds_its_distance(on_infeasible: str, acceleration: float | None) -> None:
    """The hand comes to min_distance (10 mm) of the mesh and holds it to 0.1 mm by coal,
    raising nothing and relaxing nothing while clear (with the points misread it raised at
    step 2, or went 80-132 mm into the mesh)."""
    least, relaxed = _pushed(on_infeasible, acceleration)
    assert 0.0099 <= least < 0.011, least
    assert relaxed == 0


def _mpc_at_a_jumping_cube(convex: bool, qp_form: str, steps: int) -> tuple[int, int, float]:
    """An MPC (rti, N = 10, position, velocity and acceleration limits, on_infeasible
    "relax") driving the Panda's hand into a 0.16 m cube mesh, which jumps at the arm once
    it has settled at min_distance (10 mm), to 4 mm of its nearest link: the relaxed steps,
    those that brought a pair already inside min_distance closer (coal), and the least
    distance (m)."""
    robot = qpik.robots.panda()
    hand = robot.fk(robot.q_neutral)[:3, 3]
    cube = blocks(((0.16, 0.16, 0.16), (0.0, 0.0, 0.0))) if not convex else Mesh(_CORNERS * 0.16, _FACES)
    obstacle = Obstacle(cube, pose=translation(hand + np.array([0.3, 0.0, -0.02])), name="cube")
    avoid = CollisionAvoidance(
        [obstacle], self_collision=False, min_distance=0.01, influence_distance=0.05, on_infeasible="relax"
    )
    track = qpik.tasks.FrameTask(position_weight=1.0, orientation_weight=0.5)
    limits = [JointPositionLimits(), JointVelocityLimits(), JointAccelerationLimits()]
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3)
    mpc = qpik.MPC(
        robot, [track, posture], [*limits, avoid], horizon=10, dt=0.01, time_budget=None, qp_form=qp_form
    )
    pairs = avoid.pairs(robot)

    def measured(q: np.ndarray) -> np.ndarray:
        return np.array(
            [coal_contact(p.a.shape, placed(robot, p.a, q), cube, obstacle.pose)[0] for p in pairs]
        )

    target = robot.fk(robot.q_neutral)
    target[:3, 3] = obstacle.pose[:3, 3]
    track.set_target(target)
    q, relaxed, closer, least = robot.q_neutral.copy(), 0, 0, np.inf
    for k in range(steps):
        before = measured(q)
        if k == 149:  # settled at min_distance: the jump, along the nearest pair's normal
            nearest = min(qpik.collision.distances(robot, q, [obstacle], False), key=lambda r: r.distance)
            obstacle.set_pose(translation(obstacle.pose[:3, 3] - (before.min() - 0.004) * nearest.normal))
            before = measured(q)
        q = robot.integrate(q, mpc.step(q), 0.01)
        after = measured(q)
        relaxed += bool(mpc.last.relaxed)
        closer += bool(mpc.last.relaxed and np.any((before < 0.01) & (after < before - 1e-6)))
        least = min(least, float(after.min()))
    return relaxed, closer, least


@pytest.mark.parametrize("qp_form", ["condensed", "stage"])
@pytest.mark.parametrize("convex", [False, True])
def test_an_mpc_relaxes_when_a_mesh_jumps_at_the_arm(convex: bool, qp_form: str) -> None:
    """The MPC relaxes its first stage (the python-fcl rows of a non-convex mesh, or the
    compiled rows of its hull) instead of raising InfeasibleError, and no relaxed step
    brings a pair inside min_distance closer. Widening each relaxed row to its own reach
    over the first input's box left rows that no one input met together (the compiled
    rows raised at the jump), and rows met exactly at a corner of the box, which DAQP
    then called infeasible (the fcl rows raised on the approach, step 29)."""
    relaxed, closer, least = _mpc_at_a_jumping_cube(convex, qp_form, 160)
    assert relaxed > 0
    assert closer == 0
    assert least > 0.0035, least
