"""Collision avoidance: the built-in capsule models, the watched pairs, the rows against
finite differences, and long hostile runs that must hold the minimum distance."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import qpik
from qpik.collision import (
    Box,
    Capsule,
    Mesh,
    Obstacle,
    PairDistances,
    Sphere,
    collision_pairs,
    distance,
    pieces,
)
from qpik.collision.mesh import mesh_distance
from qpik.collision.pairs import closed_form, measured, placed, pose
from qpik.constraints import (
    CollisionAvoidance,
    JointAccelerationLimits,
    JointPositionLimits,
    JointVelocityLimits,
)
from tests.conftest import requires_compiler

ARMS = ["panda", "ur5e", "iiwa14", "puma560", "planar_2link"]
DT = 0.01


def _box(centre: list[float], size: list[float], name: str = "box") -> Obstacle:
    return Obstacle(Box(size), pose=qpik.spatial.translation(np.array(centre)), name=name)


@pytest.mark.parametrize("name", ARMS)
def test_builtin_capsules_cover_the_chain_and_only_neighbours_touch(name: str) -> None:
    robot = getattr(qpik.robots, name)()
    assert robot.geometry, "every built-in arm ships a collision model"
    q = robot.q_neutral
    # every joint centre on the chain lies inside some shape: no gaps along the arm (Franka's
    # own self-collision model leaves joint 3's centre 1 cm outside its capsules)
    for frame in robot.frame_names[1:-1]:
        origin = robot.fk(q, frame)
        point = qpik.collision.Obstacle(Sphere(1e-6), pose=origin)
        inside = [
            distance(g.shape, robot.fk(q, g.frame) @ g.offset, point.shape, point.pose).distance
            for g in robot.geometry
        ]
        assert min(inside) < (0.015 if name == "panda" else 0.0), f"{name}: {frame}'s origin is not covered"
    # at the neutral pose, no two shapes overlap unless their bodies are neighbours
    watched = collision_pairs(robot, (), self_collision=True, min_distance=-1.0)
    for pair in watched:
        T_a = robot.fk(q, pair.a.frame) @ pair.a.offset
        T_b = robot.fk(q, pair.b.frame) @ pair.b.offset
        assert distance(pair.a.shape, T_a, pair.b.shape, T_b).distance > 0.0, pair.name


def test_pairs_leave_out_neighbours_and_honour_exclude_and_include() -> None:
    robot = qpik.robots.panda()
    pairs = {frozenset((p.a.name, p.b.name)) for p in collision_pairs(robot, (), True, 0.005)}
    assert frozenset(("link1_1", "link2_2")) not in pairs  # neighbours
    assert frozenset(("link7_8", "link7_9")) not in pairs  # one body
    assert frozenset(("link1_1", "link5_5")) in pairs
    fewer = collision_pairs(robot, (), True, 0.005, exclude=[("link1_1", "link5_5")])
    assert frozenset(("link1_1", "link5_5")) not in {frozenset((p.a.name, p.b.name)) for p in fewer}
    more = collision_pairs(robot, (), True, 0.005, include=[("link1_1", "link2_2")])
    assert frozenset(("link1_1", "link2_2")) in {frozenset((p.a.name, p.b.name)) for p in more}
    box = _box([0.5, 0, 0.3], [0.1, 0.2, 0.2])
    with_box = collision_pairs(robot, (box,), True, 0.005)
    assert len(with_box) == len(pairs) + len(robot.geometry)
    with pytest.raises(qpik.InvalidInputError, match="exclude"):
        collision_pairs(robot, (), True, 0.005, exclude=[("link1_1", "nowhere")])


def test_pair_distances_match_the_pairwise_closed_form() -> None:
    robot = qpik.robots.ur5e()
    box = _box([0.4, 0.2, 0.3], [0.2, 0.2, 0.2])
    q = robot.q_neutral + 0.3
    records = qpik.collision.distances(robot, q, [box])
    assert records and all(np.isfinite(r.distance) for r in records)
    for record in records[:8]:
        a = next(g for g in robot.geometry if g.name == record.a)
        T_b = box.pose if record.b == "box" else None
        if T_b is None:
            b = next(g for g in robot.geometry if g.name == record.b)
            shape_b, T_b = b.shape, robot.fk(q, b.frame) @ b.offset
        else:
            shape_b = box.shape
        exact = distance(a.shape, robot.fk(q, a.frame) @ a.offset, shape_b, T_b)
        assert record.distance == pytest.approx(exact.distance, abs=1e-12)
        np.testing.assert_allclose(record.point_a, exact.point_a, atol=1e-12)


def _stage_rows(controller: qpik.Controller) -> tuple[np.ndarray, np.ndarray]:
    out = controller.problem.function.outputs
    return out["C"], out["l"][:, 0]


@pytest.mark.parametrize("name", ["panda", "ur5e"])
def test_each_row_is_the_derivative_of_its_piece(name: str) -> None:
    """Every row in range equals the central difference of its piece's distance along q."""
    robot = getattr(qpik.robots, name)()
    box = _box([0.35, 0.1, 0.35], [0.12, 0.3, 0.25])
    avoid = CollisionAvoidance([box], min_distance=0.0, influence_distance=0.5)
    task = qpik.tasks.PostureTask(robot.q_neutral)
    controller = qpik.Controller(robot, [task], [avoid])
    chain = robot.symbolic
    pieces_of = []
    for pair in avoid.pairs(robot):
        T_b = ca.DM(box.pose) if isinstance(pair.b, Obstacle) else pose(chain, pair.b)
        pieces_of += [c.distance for _, c in pieces(pair.a.shape, pose(chain, pair.a), pair.b.shape, T_b)]
    piece_distance = ca.Function("d", [chain.q], [ca.vertcat(*pieces_of)])
    rng = np.random.default_rng(3)
    checked = 0
    h = 1e-6
    for _ in range(8):
        q = np.clip(robot.q_neutral + rng.normal(scale=0.4, size=robot.n), robot.q_min, robot.q_max)
        controller.problem.q[...] = q
        controller.problem.dt[0] = DT
        controller.problem.trigger()
        C, l = _stage_rows(controller)
        steps = h * np.eye(robot.n)
        gradient = np.column_stack(
            [
                (np.array(piece_distance(q + e)).ravel() - np.array(piece_distance(q - e)).ravel()) / (2 * h)
                for e in steps
            ]
        )
        on = np.isfinite(l)
        # a row is the piece's gradient scaled to unit length (the bound is scaled alike)
        size = np.linalg.norm(gradient, axis=1, keepdims=True)
        smooth = np.all(np.abs(C * size - gradient) < 1e-3, axis=1)  # away from the kinks
        assert np.mean(smooth[on]) > 0.9
        np.testing.assert_allclose((C * size)[on & smooth], gradient[on & smooth], atol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(C[on], axis=1), 1.0)
        checked += int(np.sum(on & smooth))
    assert checked > 150


def _box_and_ball() -> list[Obstacle]:
    ball = Obstacle(Sphere(0.08), pose=qpik.spatial.translation(np.array([0.0, 0.45, 0.4])), name="ball")
    return [_box([0.45, 0.0, 0.35], [0.1, 0.3, 0.2]), ball]


def _hostile_run(
    robot: qpik.Robot, obstacles: list[Obstacle], steps: int, seed: int, solver: str = "daqp"
) -> tuple[float, int]:
    """Partly unreachable targets through the obstacles; the worst distance of any watched
    pair at any step (less its own minimum: min_distance, or the pair's floor where it is
    always closer) and the steps spent within 1 mm of it."""
    ds = 0.01
    avoid = CollisionAvoidance(obstacles, min_distance=ds)
    frame = qpik.tasks.FrameTask(orientation_weight=0.1)
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3)
    limits = [JointPositionLimits(), JointVelocityLimits(), avoid]
    controller = qpik.Controller(robot, [frame, posture], limits, solver=solver)
    monitor = PairDistances(robot, obstacles, self_collision=True, min_distance=ds)
    watched = avoid.pairs(robot)
    assert [p.name for p in monitor.pairs] == [p.name for p in watched]
    least = np.array([ds if p.floor is None else min(ds, p.floor) for p in watched])
    rng = np.random.default_rng(seed)
    q, T0 = robot.q_neutral.copy(), robot.fk(robot.q_neutral)
    worst, pressed = np.inf, 0
    for k in range(steps):
        if k % 100 == 0:
            goal = T0.copy()
            goal[:3, 3] = rng.uniform([-0.2, -0.6, 0.0], [0.9, 0.6, 0.9])
            frame.set_target(goal)
        q = q + DT * controller.step(q, DT)
        assert np.all(q <= robot.q_max + 1e-9) and np.all(q >= robot.q_min - 1e-9)
        d = monitor.values(q) - least + ds  # each pair's distance as if its minimum were ds
        worst = min(worst, float(d.min()))
        pressed += bool(np.any(d < ds + 1e-3))
    return worst, pressed


@pytest.mark.parametrize("name", ["panda", "ur5e"])
def test_the_minimum_distance_holds_through_10000_hostile_steps(name: str) -> None:
    robot = getattr(qpik.robots, name)()
    worst, pressed = _hostile_run(robot, _box_and_ball(), 10_000, seed=1)
    assert worst >= 0.01 - 1e-4
    assert pressed > 200  # the arm did press against the obstacles


def test_a_target_inside_the_base_does_not_fold_the_arm_into_itself() -> None:
    robot = qpik.robots.panda()
    avoid = CollisionAvoidance(min_distance=0.01)
    task = qpik.tasks.PositionTask()
    task.set_target(qpik.spatial.translation(np.array([0.05, 0.0, 0.1])))
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3)
    limits = [JointPositionLimits(), JointVelocityLimits(), avoid]
    controller = qpik.Controller(robot, [task, posture], limits)
    monitor = PairDistances(robot, (), self_collision=True, min_distance=0.01)
    q, worst = robot.q_neutral.copy(), np.inf
    for _ in range(1500):
        q = q + DT * controller.step(q, DT)
        worst = min(worst, float(monitor.values(q).min()))
    assert 0.01 - 1e-4 <= worst < 0.011  # pressed against itself, never closer


def test_a_reachable_target_beside_the_obstacle_is_still_reached() -> None:
    robot = qpik.robots.panda()
    box = _box([0.45, -0.3, 0.3], [0.15, 0.15, 0.3])
    avoid = CollisionAvoidance([box], min_distance=0.01)
    task = qpik.tasks.FrameTask()
    goal = robot.fk(robot.q_neutral)
    goal[:3, 3] += [0.1, 0.15, -0.1]
    task.set_target(goal)
    controller = qpik.Controller(robot, [task], [JointPositionLimits(), JointVelocityLimits(), avoid])
    q = robot.q_neutral.copy()
    for _ in range(400):
        q = q + DT * controller.step(q, DT)
    assert np.linalg.norm(robot.fk(q)[:3, 3] - goal[:3, 3]) < 1e-3


def test_a_robot_with_a_single_shape_holds_the_distance() -> None:
    """One robot shape against one obstacle: the compiled rows have a single shape's pose."""
    robot = qpik.robots.planar_2link()
    robot.clear_geometry()
    robot.attach("tool", Sphere(0.05))
    ball = Obstacle(Sphere(0.1), pose=qpik.spatial.translation(np.array([0.9, 0.9, 0.0])), name="ball")
    avoid = CollisionAvoidance([ball], self_collision=False, min_distance=0.01)
    task = qpik.tasks.PositionTask(frame="tool")
    task.set_target(np.array([0.9, 0.9, 0.0]))  # the ball's centre
    controller = qpik.Controller(robot, [task], [JointPositionLimits(), JointVelocityLimits(), avoid])
    monitor = PairDistances(robot, [ball], self_collision=False, min_distance=0.01)
    q = np.array([0.1, 0.2])
    for _ in range(300):
        q = q + DT * controller.step(q, DT)
        assert monitor.values(q).min() >= 0.01 - 1e-4
    assert monitor.values(q).min() < 0.011  # it pressed against the ball


@requires_compiler
@pytest.mark.parametrize("name", ["panda", "ur5e", "planar_2link"])
@pytest.mark.parametrize("braking", [False, True])
def test_the_compiled_loop_over_pairs_matches_the_mx_rows(name: str, braking: bool) -> None:
    """qpik.collision.dispatch's C loop against the MX graph it replaces, run in CasADi's
    virtual machine: the same bounds (and hard floors, never above them) on every row, the
    same rows wherever a bound is finite, the same contact count; with a box, a moving
    sphere and a floor, starts near
    and far, and commands that reach the contact band; ``braking``: under velocity and
    acceleration limits (each obstacle's braking room, the floors' caps)."""
    from qpik.collision import HalfSpace

    robot = qpik.robots.BUILTIN[name]()
    centre = robot.fk(robot.q_neutral)[:3, 3]
    ball = Obstacle(
        Sphere(0.08),
        pose=qpik.spatial.translation(centre + np.array([0.05, 0.0, 0.0])),
        name="ball",
        twist=[0.0, 0.3, 0.0, 0.0, 0.0, 0.5],
    )
    floor = Obstacle(HalfSpace(), pose=qpik.spatial.translation(np.array([0.0, 0.0, 0.05])), name="floor")
    obstacles = [_box(list(centre + np.array([0.0, 0.1, -0.1])), [0.1, 0.3, 0.1]), ball, floor]
    avoid = CollisionAvoidance(obstacles, min_distance=0.02, influence_distance=0.08)
    limits = [JointVelocityLimits(), JointAccelerationLimits(10.0)] if braking else []
    controller = qpik.Controller(robot, [qpik.tasks.FrameTask()], [*limits, avoid])
    problem = controller.problem
    stage = problem.stages[0]
    assert stage.mode == "compiled"
    # the definition: the rows from (q, dt, qd_prev, params, *obstacles), kinematics included
    # (the controller's stage reads them from the problem's function)
    import dataclasses

    from qpik.context import BuildContext

    ctx = BuildContext.for_owner(robot, avoid)[0]
    if braking:
        ctx = dataclasses.replace(ctx, limits={"a_max": (10.0,) * robot.n, "v_max": tuple(robot.v_max)})
    definition = avoid.build(ctx).stage.function
    rng = np.random.default_rng(5)
    lo, hi = np.maximum(robot.q_min, -np.pi), np.minimum(robot.q_max, np.pi)
    seen_rows = seen_contact = 0
    for trial in range(200):
        q = robot.q_neutral + 0.3 * rng.standard_normal(robot.n) if trial % 2 else rng.uniform(lo, hi)
        stage.inputs[0][...] = q
        stage.inputs[1][...] = 0.01
        stage.inputs[2][...] = rng.standard_normal(robot.n)
        problem.function.trigger()
        stage.trigger()
        C, l, u, contact, floor = (np.array(x) for x in definition(*(ca.DM(x) for x in stage.inputs[:-1])))
        on = np.isfinite(l.ravel())
        np.testing.assert_array_equal(stage.outputs["l"].ravel(), l.ravel())
        np.testing.assert_array_equal(stage.outputs["floor"].ravel()[on], floor.ravel()[on])
        assert np.all(floor.ravel()[on] <= l.ravel()[on])
        np.testing.assert_array_equal(stage.outputs["u"].ravel(), u.ravel())
        np.testing.assert_array_equal(stage.outputs["C"][on], C.T[on])
        assert stage.outputs["contact"][0, 0] == contact.item()
        seen_rows += on.sum()
        seen_contact += contact.item() > 0
    assert seen_rows > 30 and seen_contact > 0, (seen_rows, seen_contact)


def test_the_screening_bounds_never_exceed_the_distance() -> None:
    """The broad phase's lower bounds (qpik.collision.screening) below the exact distance,
    and those against a box tighter than a bounding ball's, on random poses."""
    from qpik.collision.screening import _lower_bound, bounding_radius

    rng = np.random.default_rng(7)
    shapes = [Sphere(0.05), Capsule(0.04, 0.3), Box([0.1, 0.4, 0.05])]
    tighter = 0
    for _ in range(300):
        a, b = shapes[rng.integers(3)], shapes[rng.integers(2)]  # b round: a closed form
        T_a = qpik.spatial.translation(rng.uniform(-0.4, 0.4, 3)) @ _random_rotation(rng)
        T_b = qpik.spatial.translation(rng.uniform(-0.4, 0.4, 3)) @ _random_rotation(rng)
        bound = float(_lower_bound(a, ca.DM(T_a), b, ca.DM(T_b)))
        exact = distance(a, T_a, b, T_b).distance
        assert bound <= exact + 1e-12
        balls = np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]) - bounding_radius(a) - bounding_radius(b)
        if isinstance(a, Box):
            assert bound >= balls - 1e-12
            tighter += bound > balls + 1e-3
    assert tighter > 20


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.linalg.qr(rng.standard_normal((3, 3)))[0] * [1, 1, 1]
    if np.linalg.det(T[:3, :3]) < 0:
        T[:3, 0] *= -1
    return T


@pytest.mark.parametrize("relax", [False, True])
def test_an_obstacle_moving_into_the_arm(relax: bool) -> None:
    """A ball at 0.3 m/s into the resting Panda's forearm: the arm gets out of the way,
    never closer than 1 mm below the minimum distance while it can still move; pinned
    (the ball caught in the elbow's crook, where no joint rate opens both links' gaps at
    once), the controller raises naming the pair, or relaxes."""
    robot = qpik.robots.panda()
    elbow = robot.fk(robot.q_neutral, "link4")[:3, 3]
    start = elbow + np.array([0.3, 0.0, 0.0])
    velocity = np.array([-0.3, 0.0, 0.0])
    ball = Obstacle(Sphere(0.05), pose=qpik.spatial.translation(start), name="ball")
    avoid = CollisionAvoidance([ball], min_distance=0.01, on_infeasible="relax" if relax else "raise")
    hold = qpik.tasks.PostureTask(robot.q_neutral, weight=1.0)
    controller = qpik.Controller(robot, [hold], [JointPositionLimits(), JointVelocityLimits(), avoid])
    monitor = PairDistances(robot, [ball], self_collision=False)
    q, worst, pinned, moved = robot.q_neutral.copy(), np.inf, None, 0.0
    for k in range(150):
        centre = start + velocity * k * DT
        ball.set_pose(qpik.spatial.translation(centre), twist=np.r_[velocity, 0, 0, 0])
        try:
            q = q + DT * controller.step(q, DT)
        except qpik.InfeasibleError as exc:
            assert not relax and "ball" in str(exc)
            pinned = k
            break
        moved = max(moved, float(np.linalg.norm(q - robot.q_neutral)))
        if controller.last.relaxed and pinned is None:
            pinned = k
        if pinned is None:
            worst = min(worst, float(monitor.values(q).min()))
    assert pinned is not None and pinned > 50  # it got out of the way for a while
    assert moved > 0.1
    assert worst >= 0.01 - 1e-3


def test_a_start_inside_the_minimum_distance_is_feasible_and_does_not_go_deeper() -> None:
    robot = qpik.robots.panda()
    tip = robot.fk(robot.q_neutral)[:3, 3]
    ball = Obstacle(
        Sphere(0.05), pose=qpik.spatial.translation(tip + np.array([0.0, 0.0, -0.09])), name="ball"
    )
    avoid = CollisionAvoidance([ball], self_collision=False, min_distance=0.05, influence_distance=0.1)
    task = qpik.tasks.PositionTask()
    task.set_target(qpik.spatial.translation(tip + np.array([0.0, 0.0, -0.3])))  # straight through the ball
    controller = qpik.Controller(robot, [task], [JointPositionLimits(), JointVelocityLimits(), avoid])
    monitor = PairDistances(robot, [ball], self_collision=False)
    q = robot.q_neutral.copy()
    first = float(monitor.values(q).min())
    assert first < 0.05 - 0.001  # deeper than the recovery band
    for _ in range(100):
        q = q + DT * controller.step(q, DT)
        assert float(monitor.values(q).min()) >= first - 1e-4


@pytest.mark.parametrize("solver", ["proxsuite", "osqp", "qpsolvers:quadprog"])
def test_every_backend_holds_the_distance(solver: str) -> None:
    worst, pressed = _hostile_run(qpik.robots.panda(), _box_and_ball(), 1500, seed=1, solver=solver)
    assert worst >= 0.01 - 1e-4
    assert pressed > 50


def test_collision_rows_act_at_every_priority_level() -> None:
    robot = qpik.robots.panda()
    box = _box([0.45, 0.0, 0.35], [0.1, 0.3, 0.2])
    avoid = CollisionAvoidance([box], min_distance=0.01)
    reach = qpik.tasks.PositionTask(priority=0)
    reach.set_target(qpik.spatial.translation(np.array([0.6, 0.0, 0.35])))
    posture = qpik.tasks.PostureTask(robot.q_neutral + 0.5, priority=1, weight=1.0)
    controller = qpik.Controller(
        robot, [reach, posture], [JointPositionLimits(), JointVelocityLimits(), avoid]
    )
    monitor = PairDistances(robot, [box], self_collision=True, min_distance=0.01)
    q, worst = robot.q_neutral.copy(), np.inf
    for _ in range(400):
        q = q + DT * controller.step(q, DT)
        worst = min(worst, float(monitor.values(q).min()))
    assert worst >= 0.01 - 1e-4


def test_max_pairs_bounds_the_rows_the_qp_sees() -> None:
    robot = qpik.robots.panda()
    box = _box([0.45, 0.0, 0.35], [0.1, 0.3, 0.2])
    avoid = CollisionAvoidance([box], min_distance=0.01, influence_distance=0.5, max_pairs=4)
    controller = qpik.Controller(robot, [qpik.tasks.PostureTask(robot.q_neutral)], [avoid])
    controller.step(robot.q_neutral, DT)
    assert controller.problem.levels[0].qp.sizes[1] <= 4
    _, l = _stage_rows(controller)
    kept = l[controller.problem.qp_rows()]
    assert np.all(kept >= np.sort(l[np.isfinite(l)])[-4])  # the closest won


def test_bad_input_is_named() -> None:
    robot = qpik.robots.panda()
    with pytest.raises(qpik.InvalidInputError, match="influence_distance"):
        CollisionAvoidance(min_distance=0.05, influence_distance=0.05)
    with pytest.raises(qpik.InvalidInputError, match="radius"):
        Capsule(-0.1, 0.2)
    with pytest.raises(qpik.InvalidInputError, match="size"):
        Box([0.1, -0.1, 0.1])
    with pytest.raises(qpik.InvalidInputError, match="pose"):
        Obstacle(Sphere(0.1), pose=np.full((4, 4), np.nan))
    with pytest.raises(qpik.FrameNotFoundError):
        robot.attach("no_such_frame", Sphere(0.1))
    with pytest.raises(qpik.InvalidInputError, match="obstacles"):
        CollisionAvoidance(obstacles=[Sphere(0.1)])  # type: ignore[list-item]
    with pytest.raises(qpik.InvalidInputError, match="max_pairs"):
        CollisionAvoidance(max_pairs=0)
    bare = qpik.Robot.from_dh([qpik.dh.DHRow(a=1.0, alpha=0.0, d=0.0)], name="bare")
    with pytest.raises(qpik.InvalidInputError, match="geometry"):
        qpik.Controller(bare, [qpik.tasks.PostureTask([0.0])], [CollisionAvoidance()])


_URDF = """<robot name="two">
  <link name="base"><collision><geometry><box size="0.2 0.2 0.1"/></geometry></collision></link>
  <link name="upper">
    <collision name="upper_rod"><origin xyz="0 0 0.2"/>
      <geometry><cylinder radius="0.04" length="0.3"/></geometry></collision>
    <collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.04"/></geometry></collision>
    <collision><origin xyz="0 0 0.35"/><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <link name="fore">{fore}</link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
  <joint name="j2" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0 0 0.4"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" velocity="2" effort="1"/></joint>
</robot>"""
_SPHERE = '<collision><origin xyz="0.1 0 0"/><geometry><sphere radius="0.03"/></geometry></collision>'


def test_urdf_collision_primitives_load_and_round_trip() -> None:
    robot = qpik.Robot.from_urdf(_URDF.format(fore=_SPHERE))
    shapes = {g.name: g for g in robot.geometry}
    assert isinstance(shapes["base_0"].shape, Box)
    assert shapes["upper_rod"].shape == Capsule(0.04, 0.3)  # the cylinder and its two caps
    assert len([g for g in robot.geometry if g.frame == "upper"]) == 1
    assert shapes["fore_0"].shape == Sphere(0.03)
    again = qpik.Robot.from_urdf(robot.to_urdf())
    q = np.array([0.3, -0.7])
    for a, b in zip(robot.geometry, again.geometry, strict=True):
        assert a.shape == b.shape
        np.testing.assert_allclose(
            robot.fk(q, a.frame) @ a.offset, again.fk(q, b.frame) @ b.offset, atol=1e-12
        )
    kinematics_only = qpik.Robot.from_urdf(_URDF.format(fore=_SPHERE), geometry=False)
    assert kinematics_only.geometry == ()


def test_srdf_disable_collisions_leaves_the_pair_out() -> None:
    srdf = '<robot name="two"><disable_collisions link1="base" link2="fore" reason="Never"/></robot>'
    robot = qpik.Robot.from_urdf(_URDF.format(fore=_SPHERE), srdf=srdf)
    assert frozenset(("base", "fore")) in robot.disabled_collisions
    names = {p.name for p in collision_pairs(robot, (), True, -1.0)}
    assert "base_0–fore_0" not in names


@pytest.mark.parametrize("name", ARMS)
def test_to_mjcf_loads_in_mujoco_with_the_same_kinematics_and_geometry(name: str) -> None:
    mujoco = pytest.importorskip("mujoco")
    robot = getattr(qpik.robots, name)()
    model = mujoco.MjModel.from_xml_string(robot.to_mjcf())
    data = mujoco.MjData(model)
    assert model.ngeom == len(robot.geometry) and model.nq == robot.n
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = np.clip(rng.normal(size=robot.n), robot.q_min, robot.q_max)
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        for frame in robot.frame_names:
            site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, frame)
            T = robot.fk(q, frame)
            np.testing.assert_allclose(data.site_xpos[site], T[:3, 3], atol=1e-9)
            np.testing.assert_allclose(data.site_xmat[site].reshape(3, 3), T[:3, :3], atol=1e-9)
        for item in robot.geometry:
            geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, item.name)
            T = robot.fk(q, item.frame) @ item.offset
            np.testing.assert_allclose(data.geom_xpos[geom], T[:3, 3], atol=1e-9)
            np.testing.assert_allclose(data.geom_xmat[geom].reshape(3, 3), T[:3, :3], atol=1e-9)


_CUBE = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])


def _cube_obj(path: Path, edge: float) -> Path:
    """An OBJ file of a cube of ``edge`` (m), centred: 8 vertices, 12 triangles."""
    faces = [(1, 3, 4), (1, 4, 2), (5, 6, 8), (5, 8, 7), (1, 2, 6), (1, 6, 5)]
    faces += [(3, 7, 8), (3, 8, 4), (1, 5, 7), (1, 7, 3), (2, 4, 8), (2, 8, 6)]
    lines = [f"v {x * edge} {y * edge} {z * edge}" for x, y, z in _CUBE] + [
        f"f {a} {b} {c}" for a, b, c in faces
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_mesh_distance_is_the_closed_form_of_its_box(tmp_path: Path) -> None:
    mesh = Mesh.load(_cube_obj(tmp_path / "cube.obj", 0.2))
    assert len(mesh.vertices) == 8
    rng = np.random.default_rng(5)
    for _ in range(20):
        T_a = qpik.spatial.transform(qpik.spatial.so3_exp(rng.normal(size=3)), rng.normal(size=3) * 0.1)
        T_b = qpik.spatial.translation(rng.normal(size=3) * 0.6)
        exact = distance(Box([0.2, 0.2, 0.2]), T_a, Capsule(0.03, 0.1), T_b)
        d, p_a, p_b = mesh_distance(mesh, T_a, Capsule(0.03, 0.1), T_b)
        assert d == pytest.approx(max(exact.distance, 0.0), abs=1e-5)  # fcl's GJK tolerance
        if exact.distance > 1e-3:  # witness points: on each shape, d apart
            assert np.linalg.norm(p_b - p_a) == pytest.approx(d, abs=1e-5)
            on_box = distance(Box([0.2, 0.2, 0.2]), T_a, Sphere(1e-9), qpik.spatial.translation(p_a))
            assert on_box.distance == pytest.approx(0.0, abs=1e-4)


def test_a_non_convex_mesh_keeps_its_triangles(tmp_path: Path) -> None:
    """An L of two cubes: its convex hull fills the notch, its triangles (fcl BVH) do not."""
    cube = Mesh.load(_cube_obj(tmp_path / "cube.obj", 0.1), convex=False)
    v, f = cube.vertices, cube.faces
    ell = Mesh(
        np.vstack([v, v + np.array([0.1, 0, 0]), v + np.array([0, 0.1, 0])]),
        np.vstack([f, f + 8, f + 16]),
        convex=False,
    )
    hull = Mesh(ell.vertices, ell.faces)
    probe = qpik.spatial.translation(np.array([0.12, 0.12, 0.0]))  # in the notch
    assert mesh_distance(ell, np.eye(4), Sphere(0.01), probe)[0] == pytest.approx(0.07 - 0.01, abs=1e-5)
    assert mesh_distance(hull, np.eye(4), Sphere(0.01), probe)[0] < 0.03
    with pytest.raises(qpik.InvalidInputError, match="vertices"):
        Mesh(np.zeros((3, 3)), np.zeros((0, 3), dtype=int))


def test_urdf_meshes_load_through_package_dirs_and_a_missing_one_is_named(tmp_path: Path) -> None:
    """A mesh found through package_dirs and through the URDF's own folder; a missing one
    leaves the kinematics loadable, warns, and makes collision checking refuse the robot."""
    (tmp_path / "pkg" / "meshes").mkdir(parents=True)
    _cube_obj(tmp_path / "pkg" / "meshes" / "fore.obj", 0.1)
    mesh = (
        '<collision><geometry><mesh filename="package://pkg/meshes/fore.obj" scale="2 2 2"/>'
        "</geometry></collision>"
    )
    robot = qpik.Robot.from_urdf(_URDF.format(fore=mesh), package_dirs=[tmp_path])
    fore = next(g for g in robot.geometry if g.frame == "fore")
    assert isinstance(fore.shape, Mesh) and np.max(np.abs(fore.shape.vertices)) == pytest.approx(0.1)
    urdf = tmp_path / "pkg" / "two.urdf"  # the URDF's own folder is searched too
    urdf.write_text(_URDF.format(fore=mesh))
    assert any(isinstance(g.shape, Mesh) for g in qpik.Robot.from_urdf(urdf).geometry)
    gone = mesh.replace("fore.obj", "gone.stl")
    with pytest.warns(UserWarning, match=r"gone\.stl"):
        holed = qpik.Robot.from_urdf(_URDF.format(fore=gone), package_dirs=[tmp_path])
    assert dict(holed.missing_geometry) == {"fore": ("package://pkg/meshes/gone.stl",)}
    with pytest.raises(qpik.InvalidInputError, match=r"fore.*gone\.stl"):
        collision_pairs(holed)
    assert qpik.Robot.from_urdf(_URDF.format(fore=gone), geometry=False).geometry == ()


def test_mesh_obstacles_and_mesh_links_hold_the_distance(tmp_path: Path) -> None:
    """A mesh obstacle on the path of the hand, and a mesh on the hand against a box (their
    rows from the compiled convex distances): python-fcl's distance holds the minimum
    to 0.3 mm (one witness pair where two polytope faces meet, so a turning face can dip
    in by a fraction of a mm)."""
    robot = qpik.robots.panda()
    robot.attach("tool", Mesh(_CUBE * 0.06, np.zeros((0, 3), dtype=int)), name="hand_mesh")
    wall_mesh = Mesh.load(_cube_obj(tmp_path / "wall.obj", 0.2))
    wall = Obstacle(wall_mesh, pose=qpik.spatial.translation(np.array([0.55, 0.0, 0.35])), name="wall")
    box = _box([0.3, 0.4, 0.3], [0.1, 0.1, 0.3])
    avoid = CollisionAvoidance([wall, box], min_distance=0.01)
    task = qpik.tasks.PositionTask()
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3)
    controller = qpik.Controller(
        robot, [task, posture], [JointPositionLimits(), JointVelocityLimits(), avoid]
    )
    pairs = avoid.pairs(robot)
    compiled = {p.name for p in pairs if measured(p) and not closed_form(p)}
    assert {"hand_mesh–wall", "hand_mesh–box", "link3_3–wall"} <= compiled

    def referee(q: np.ndarray) -> float:  # python-fcl, unsigned (0 in contact)
        return min(
            mesh_distance(p.a.shape, placed(robot, p.a, q), p.b.shape, placed(robot, p.b, q))[0]
            for p in pairs
        )

    q, worst = robot.q_neutral.copy(), np.inf
    for goal in ([0.7, 0.0, 0.35], [0.3, 0.5, 0.3]):  # through the wall, then into the box
        task.set_target(qpik.spatial.translation(np.array(goal)))
        for _ in range(300):
            q = q + DT * controller.step(q, DT)
            worst = min(worst, referee(q))
    assert 0.01 - 3e-4 <= worst < 0.011


def test_to_mjcf_writes_meshes_where_qpik_has_them() -> None:
    mujoco = pytest.importorskip("mujoco")
    robot = qpik.robots.panda()
    corner = _CUBE * 0.06 + 0.04  # not centred on its frame: MuJoCo moves the geom frame, not the mesh
    robot.attach("tool", Mesh(corner, np.zeros((0, 3), dtype=int)), name="hand_mesh")
    model = mujoco.MjModel.from_xml_string(robot.to_mjcf())
    data = mujoco.MjData(model)
    q = robot.q_neutral
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "hand_mesh")
    mesh = model.geom_dataid[geom]
    start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    local = model.mesh_vert[start : start + count]
    world = local @ data.geom_xmat[geom].reshape(3, 3).T + data.geom_xpos[geom]
    T = robot.fk(q, "tool") @ robot.geometry[-1].offset
    ours = robot.geometry[-1].shape.vertices @ T[:3, :3].T + T[:3, 3]
    assert count == len(ours)
    np.testing.assert_allclose(np.sort(world, axis=0), np.sort(ours, axis=0), atol=1e-6)


def test_violation_is_how_far_the_closest_pair_is_inside_the_minimum_distance() -> None:
    """Constraint.violation (what qpik.solve_ik checks): CollisionAvoidance's is
    min_distance minus the closest watched pair's distance, 0 outside; a rate constraint
    has none."""
    robot = qpik.robots.panda()
    tip = robot.fk(robot.q_neutral)[:3, 3]
    box = _box(list(tip + np.array([0.0, 0.0, -0.08])), [0.1, 0.1, 0.02])
    avoid = CollisionAvoidance([box], self_collision=False, min_distance=0.02)
    closest = min(
        d.distance for d in qpik.collision.distances(robot, robot.q_neutral, [box], self_collision=False)
    )
    assert avoid.violation(robot, robot.q_neutral) == pytest.approx(max(0.0, 0.02 - closest), abs=1e-12)
    assert closest < 0.02  # the neutral pose is inside the margin: a violation is there
    box.set_pose(qpik.spatial.translation(tip + np.array([0.0, 0.0, 1.0])))
    assert avoid.violation(robot, robot.q_neutral) == 0.0  # far away now
    assert qpik.constraints.JointVelocityLimits().violation(robot, robot.q_neutral) == 0.0
