"""The collision rows written from python-fcl's witness points (qpik.collision.fcl_rows)
against the compiled rows of the same pairs: one definition of the rows, two ways of
measuring the contacts (fcl's GJK here, closed forms there)."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik.collision import Box, Obstacle, Sphere
from qpik.collision.braking import JointRates
from qpik.collision.fcl_rows import FclRows, measure
from qpik.collision.pairs import PairDistances, placed
from qpik.constraints import CollisionAvoidance, JointAccelerationLimits, JointVelocityLimits
from qpik.constraints.collision_avoidance import _rate  # the law the compiled rows get: the same for both
from tests.test_fcl_mesh import blocks


@pytest.mark.parametrize("mesh", [False, True])
@pytest.mark.parametrize("braking", [False, True])
def test_fcl_rows_are_the_compiled_rows_of_the_same_pairs(braking: bool, mesh: bool) -> None:
    """On the Panda's capsules against a box and a ball, near and in the contact band: the
    same rows on, the same bounds and rows to fcl's accuracy, the same contact verdict;
    ``braking``: under velocity and acceleration limits with the ball moving, so that the
    braking room, the ball's travel and the floors' caps enter both alike.
    ``mesh``: fcl measures the box as a non-convex mesh of its triangles (a BVH, whose
    witness points python-fcl reports in its own conventions: qpik.collision.mesh).
    (Not in penetration: python-fcl's distance is unsigned, 0 with no witness points.)"""
    robot = qpik.robots.panda()
    centre = robot.fk(robot.q_neutral)[:3, 3]
    box = Obstacle(
        Box([0.1, 0.3, 0.1]), pose=qpik.spatial.translation(centre + np.array([0.0, 0.1, -0.12])), name="box"
    )
    ball = Obstacle(
        Sphere(0.06), pose=qpik.spatial.translation(centre + np.array([0.12, 0.0, 0.0])), name="ball"
    )
    avoid = CollisionAvoidance([box, ball], self_collision=False, min_distance=0.02, influence_distance=0.08)
    limits: list[qpik.constraints.Constraint] = []
    rates = JointRates()
    if braking:
        limits = [JointVelocityLimits(), JointAccelerationLimits(10.0)]
        rates = JointRates((10.0,) * robot.n, tuple(robot.v_max))
        ball.set_pose(ball.pose, twist=np.array([-0.2, 0.05, 0.0, 0.0, 0.0, 0.0]))
    controller = qpik.Controller(robot, [qpik.tasks.FrameTask()], [*limits, avoid])
    problem, stage = controller.problem, controller.problem.stages[0]
    values = np.array([avoid.min_distance, avoid.influence_distance, avoid.gain])
    measured = avoid
    if mesh:
        triangles = Obstacle(blocks((box.shape.size, (0.0, 0.0, 0.0))), pose=box.pose, name="box")
        measured = CollisionAvoidance([triangles, ball], self_collision=False)
    fcl = FclRows(robot, measured.pairs(robot), lambda: values, _rate, rates)
    C, l, u = np.zeros((fcl.count, robot.n)), np.zeros(fcl.count), np.zeros(fcl.count)
    assert fcl.count == stage.outputs["l"].size
    monitor = PairDistances(robot, [box, ball], self_collision=False)
    rng = np.random.default_rng(3)
    pieces = [(w.pair, piece) for w in fcl.watched for piece in w.pieces]
    compared = in_band = ties = 0
    for _ in range(300):
        q = robot.q_neutral + 0.25 * rng.standard_normal(robot.n)
        # (slower under acceleration limits, whose braking room then still leaves pairs out)
        qd = (0.05 if braking else 0.5) * rng.standard_normal(robot.n)
        if monitor.values(q).min() <= 0.0 or monitor.values(q + 0.01 * qd).min() <= 0.0:
            continue
        stage.inputs[0][...], stage.inputs[1][...], stage.inputs[2][...] = q, 0.01, qd
        problem.function.trigger()
        stage.trigger()
        touching = fcl.fill(q, 0.01, qd, C, l, u)
        compiled_l = stage.outputs["l"].ravel()
        on = np.isfinite(compiled_l) & np.isfinite(l)
        # a capsule end as close as the closest points (parallel contact: the closest points
        # are not unique) repeats their row where closed forms put both at the end, but fcl
        # may put its closest points elsewhere on the contact: on in one path only
        for i in np.flatnonzero(np.isfinite(compiled_l) != np.isfinite(l)):
            pair, piece = pieces[i]
            T_a, T_b = placed(robot, pair.a, q), placed(robot, pair.b, q)
            tie = measure(pair, piece, T_a, T_b)[0] - measure(pair, ("", 0.0), T_a, T_b)[0]
            assert piece[0] and abs(tie) < 1e-4, (pair.name, piece, tie)
            ties += 1
        # fcl's GJK is exact to ~1e-5 m, which the second-order correction divides by dt (m/s)
        np.testing.assert_allclose(l[on], compiled_l[on], rtol=5e-3, atol=3e-3)
        # and the normal's direction errs by that error over the distance (mm)
        np.testing.assert_allclose(C[on], stage.outputs["C"][on], atol=1e-2)
        assert np.all(u == np.inf)
        assert touching == (stage.outputs["contact"][0, 0] > 0)
        compared += on.sum()
        in_band += touching
    assert compared > 200 and in_band > 5, (compared, in_band)
    assert ties < compared
