"""The collision soak's combinations that failed (``benchmarks/soak.py --collision``), each
with acceleration limits: the posture at priority 1 with DAQP, and proxsuite in both
set-ups. Distances are judged by coal (tests/referee.py) on every tenth step."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik import constraints as qc
from qpik.collision import Box, Obstacle, Sphere
from qpik.solvers import make_solver
from qpik.solvers.base import QP
from qpik.spatial import translation
from tests.conftest import requires_compiler
from tests.referee import coal
from tests.test_soak import soak

pytestmark = [
    requires_compiler,
    pytest.mark.skipif(coal is None, reason="coal (the referee) is not installed"),
]
TOLERANCE = 1e-4  # m below a pair's minimum that the referee accepts
NEAR = 3e-3  # m over the margin: an obstacle pair came at least this close (not vacuous)
DRIFT = 5e-4  # m: what a ball moved by set_pose alone may gain while its twist is estimated


def _holds(report: soak.CollisionReport, tolerance: float = TOLERANCE, near: float = NEAR) -> None:
    """No exception, no pair more than ``tolerance`` (m) inside its margin, an obstacle
    pair within ``near`` of it (not vacuous), the acceleration limits held."""
    assert not report.exceptions, report
    assert report.closest >= -tolerance, f"{report.closest * 1e3:.2f} mm inside the margin"
    assert report.obstacle < near, f"the arm came no nearer than {report.obstacle * 1e3:.2f} mm"
    assert report.acceleration <= 1e-8, report


# The UR5e of the soak's static scene, posture at priority 1, seed 0, at step 2820 (as it
# was when the soak found it): the wrist 122 mm from the box and closing at 0.75 m/s, the
# shoulder lift speeding towards its upper limit, which it then has to brake for at full
# deceleration; from there the targets jump every step
WRIST_AT_SPEED = (
    np.array(
        [
            6.278566328742006,
            5.967567944863625,
            -0.08528113407153376,
            -0.7792428145247184,
            2.329703871852691,
            6.154381830395604,
        ]
    ),
    np.array(
        [
            0.3239400742771849,
            0.6206321673189374,
            -2.154755134136006,
            -1.4276554344110632,
            0.6485372648258991,
            -0.5199999999996658,
        ]
    ),
)
FROM, UNTIL = 2820, 2900  # the steps of the seed's schedule replayed


def _ur5e_static_scene(robot: qpik.Robot) -> qc.CollisionAvoidance:
    """``soak.collision_soak``'s box and ball for ``robot``, and its constraint."""
    tool = robot.fk(robot.q_neutral)[:3, 3]
    reach = max(float(np.linalg.norm(tool)), 0.2)
    box = Obstacle(Box([0.1, 0.3, 0.2]), pose=translation(tool * 1.5), name="box")
    ball = Obstacle(Sphere(0.08), pose=translation(np.array([0.0, 0.6 * reach, 0.5 * reach])), name="ball")
    return qc.CollisionAvoidance([box, ball], min_distance=0.01, on_infeasible="relax")


def test_a_joint_braking_at_its_limit_does_not_drive_the_wrist_into_the_box() -> None:
    """The soak's UR5e with the posture at priority 1 went 13.3 mm into the box (15.1 mm
    from this state): its shoulder lift, braking at full deceleration before its position
    limit, carried the wrist at the box faster than the other joints could brake it, with
    the rows braking at β/4; relaxed steps then admitted what braking every joint gives,
    which let the tasks drive the wrist on. With the rows braking at β/8 and a relaxed
    step that brakes the pairs as hard as the joints allow, it stops at the margin."""
    robot = soak.make_robot("ur5e")
    avoid = _ur5e_static_scene(robot)
    controller, tracking = soak.build(robot, "2 levels", True)
    controller.add_constraint(avoid)
    margins = soak.referee_margins(robot, avoid)
    with_obstacle = np.array([isinstance(p.b, Obstacle) for p in avoid.pairs(robot)])
    rng = np.random.default_rng(0)  # the seed's schedule (what it draws does not depend on q)
    rng.normal(0, 0.05, robot.n)
    schedule = soak.hostile_targets(robot, rng, UNTIL, [robot.q_neutral])
    targets = [T for k, T in enumerate(schedule) if k >= FROM]
    assert all(T is not None for T in targets)  # the seed jumps every step there
    q, qd = (x.copy() for x in WRIST_AT_SPEED)
    worst, nearest = np.inf, np.inf
    for k in range(200):
        for task in tracking:
            task.set_target(targets[min(k, len(targets) - 1)])
        if k == 0:
            controller.step(q, soak.DT)  # built; then from the recorded state's last command
        controller.problem.qd_prev[...] = qd if k == 0 else controller.problem.qd_prev
        qd = controller.step(q, soak.DT)
        q = robot.integrate(q, qd, soak.DT)
        margin = margins(q)
        worst, nearest = min(worst, margin.min()), min(nearest, margin[with_obstacle].min())
    assert worst >= -TOLERANCE, f"{worst * 1e3:.2f} mm inside the margin"
    assert nearest < NEAR, f"the wrist came no nearer than {nearest * 1e3:.2f} mm"


def test_two_levels_beside_a_drifting_ball_hold_the_margin() -> None:
    """The soak's Panda with the posture at priority 1 and the ball drifting at up to 0.2
    m/s (its twist estimated): 51.9 mm in on relaxed steps at 232 steps (1.8 mm at the
    LM damping of eb04fb1); now within the 0.5 mm a twist estimated a step late costs
    (tests/test_collision_push.py's soak)."""
    report = soak.collision_soak("panda", True, "drifting", 3000, "2 levels", "daqp")
    _holds(report, DRIFT)


@pytest.mark.parametrize("hierarchy", ["weighted", "2 levels"])
def test_proxsuite_under_acceleration_limits_finds_the_commands_daqp_finds(hierarchy: str) -> None:
    """The UR5e with proxsuite, 1,200 hostile steps: ProxQP called 208 of these QPs
    infeasible, each of which DAQP solved with room on every row; now no exception (the
    arm stays clear of the box there: what fails is the backend, not the distance)."""
    report = soak.collision_soak("ur5e", True, "static", 1200, hierarchy, "proxsuite")
    _holds(report, near=np.inf)


def test_proxsuite_solves_a_qp_far_from_its_minimiser() -> None:
    """One row of the soak's QPs that ProxQP called primal infeasible: a target far out of
    reach gives a gradient of 1,500 against a Hessian near 0.5, and ProxQP's multipliers
    grew into a false certificate of infeasibility; DAQP and qpik's ProxQP (the objective
    scaled) find the same minimiser, on the row's bound."""
    H = np.array(
        [
            [
                0.54454379349630266,
                0.0061779464834276626,
                0.074301548772607043,
                0.024033648891257711,
                -0.26831727441838887,
                -0.13311805602025106,
            ],
            [
                0.0061779464834276626,
                0.48797685867072754,
                0.42029886082681406,
                0.29725974839743513,
                -0.017086679712021664,
                0.14992554844076830,
            ],
            [
                0.074301548772607043,
                0.42029886082681406,
                0.53421103270754666,
                0.35308879410166094,
                -0.028719562176719567,
                0.14992554844076830,
            ],
            [
                0.024033648891257711,
                0.29725974839743513,
                0.35308879410166094,
                0.32675256522042134,
                -0.011972068525891673,
                0.14992554844076830,
            ],
            [
                -0.26831727441838887,
                -0.017086679712021664,
                -0.028719562176719567,
                -0.011972068525891673,
                0.34234925696268637,
                -7.6166606873789844e-05,
            ],
            [
                -0.13311805602025106,
                0.14992554844076830,
                0.14992554844076830,
                0.14992554844076830,
                -7.6166606873789844e-05,
                0.33461818901279378,
            ],
        ]
    )
    g = np.array(
        [
            -1530.7330009329958,
            -1474.7825893138991,
            -1353.9649603451001,
            17.168840321316615,
            -119.51721393168226,
            0.75316731650198943,
        ]
    )
    C = np.array([[0.0, -0.33688330821938861, -0.93877003675339710, -0.072252714393204187, 0.0, 0.0]])
    lb = np.array(
        [
            3.079999992113349,
            2.712261141768368,
            0.8191267056215052,
            1.5414259016082594,
            3.0799999998592154,
            0.06996072754257643,
        ]
    )
    qp = QP(
        H=H,
        g=g,
        lb=lb,
        ub=lb + np.array([0.0615926, 0.08, 0.08, 0.08, 0.0615926, 0.08]),
        C=C,
        l=np.array([-1.8205482616710922]),
        u=np.array([np.inf]),
        A=np.zeros((0, 6)),
        b=np.zeros(0),
    )
    expected = make_solver("daqp").solve(qp)
    found = make_solver("proxsuite").solve(qp)
    assert C[0] @ expected == pytest.approx(qp.l[0], abs=1e-9)  # not vacuous: on the row
    np.testing.assert_allclose(found, expected, atol=1e-6)
