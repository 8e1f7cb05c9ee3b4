"""A ball that pushes into the arm under joint acceleration limits: the arm accelerates away
in time wherever it can retreat at the ball's speed, never commands past its acceleration,
velocity or position limits, and says so (``last.softened`` or ``last.relaxed``) wherever a
pair goes deeper than it started. Distances are judged by coal (tests/referee.py).

Why the arm keeps its distance (:mod:`qpik.collision.braking`,
:func:`qpik.constraints.collision_avoidance._rate`): a row holds the distance's rate
relative to the obstacle, :math:`\\dot d = r^T\\dot q - w`, so against a ball closing at a
steady w the floor brakes the relative speed at :math:`\\beta/4` to 0 at the minimum
distance, where the arm retreats at w. That needs the pair watched from
:math:`w^2/(2\\beta')` on, which the braking room grants whenever the arm can retreat at w at
all (:math:`w \\le \\sum_j |r_j| v_j`). So in the linearisation the margin holds exactly; the
referee accepts 0.1 mm as everywhere else (a twist estimated from the poses lags a step
only when the ball starts or stops). Where the ball is faster than the arm can retreat
(``v_max`` too low for the pair's levers, or joints pushed to their limits), the pair goes
in, and every step that lets it says so.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import qpik
from qpik.collision import Obstacle, Sphere
from qpik.constraints import (
    CollisionAvoidance,
    JointAccelerationLimits,
    JointPositionLimits,
    JointVelocityLimits,
)
from qpik.spatial import translation
from tests.conftest import requires_compiler
from tests.referee import coal, least_allowed, pair_distances

pytestmark = [
    requires_compiler,
    pytest.mark.skipif(coal is None, reason="coal (the referee) is not installed"),
]
TOLERANCE = 1e-4  # m deeper than at the start that the referee accepts
LIMIT_TOLERANCE = 1e-9  # relative excess over a joint limit that counts as none
DT = 0.005
RADIUS = 0.08  # the ball's, as in benchmarks/soak.py

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "soak.py"
_SPEC = importlib.util.spec_from_file_location("qpik_soak_push", _PATH)
assert _SPEC is not None and _SPEC.loader is not None
soak = importlib.util.module_from_spec(_SPEC)
sys.modules["qpik_soak_push"] = soak
_SPEC.loader.exec_module(soak)


class Push:
    """A robot holding its tool at ``q_neutral`` (frame task and posture; position, velocity
    and acceleration limits, 10 rad/s² where the robot has none), a ball and the collision
    constraint (min distance 10 mm, self-collision, relax), built once per robot."""

    def __init__(self, robot: qpik.Robot) -> None:
        self.robot = robot
        self.a_max = np.where(np.isfinite(robot.a_max), robot.a_max, 10.0)
        self.ball = Obstacle(Sphere(RADIUS), translation(np.array([5.0, 0.0, 0.0])), name="ball")
        self.avoid = CollisionAvoidance([self.ball], min_distance=0.01, on_infeasible="relax")
        self.frame = qpik.tasks.FrameTask("tool", position_weight=1.0, orientation_weight=0.5)
        posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3)
        limits = [JointPositionLimits(), JointVelocityLimits(), JointAccelerationLimits(self.a_max)]
        self.controller = qpik.Controller(robot, [self.frame, posture], [*limits, self.avoid])
        self.pairs = self.avoid.pairs(robot)
        self.allowed = least_allowed(self.pairs, self.avoid.min_distance)
        self.with_ball = np.array([p.b is self.ball for p in self.pairs])

    def margins(self, q: np.ndarray) -> np.ndarray:
        """Each pair's distance over its own minimum (m), by coal, the ball where it is now."""
        return pair_distances(self.robot, self.pairs, q) - self.allowed

    def run(self, direction: list[float], speed: float, seconds: float = 1.5, stop: float = np.inf) -> Run:
        """Drive the ball at ``speed`` (m/s) along ``direction`` at the tool, from where every
        pair with it is 40 mm beyond the margin, moved by ``set_pose`` alone (its twist
        estimated, as in the soak), until ``stop`` s; the arm and the ball are judged at
        the same instant before every step."""
        robot, ball, controller = self.robot, self.ball, self.controller
        controller.reset()
        q = robot.q_neutral.copy()
        tool = robot.fk(q)
        self.frame.set_target(tool)
        u = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
        back = 0.1
        while True:
            centre = tool[:3, 3] - u * (RADIUS + back)
            ball.set_pose(translation(centre), twist=np.zeros(6))
            if self.margins(q)[self.with_ball].min() > 0.04:
                break
            back += 0.02
        inside = np.minimum(self.margins(q), 0.0)  # a pair that starts inside may stay
        run = Run()
        previous, depth = np.zeros(robot.n), np.zeros(len(self.pairs))
        for k in range(int(seconds / DT)):
            ball.set_pose(translation(centre + u * speed * min(k * DT, stop)))
            margins = self.margins(q)
            run.closest = min(run.closest, float(margins[self.with_ball].min()))
            now = np.maximum(inside - margins, 0.0)
            run.deeper = max(run.deeper, float(now.max()))
            if np.any(now > depth + TOLERANCE) and not run.said_last:
                run.silent.append(k)
            depth = np.maximum(depth, now)
            qd = controller.step(q, DT)
            run.said_last = controller.last.softened or controller.last.relaxed
            run.said += run.said_last
            run.acceleration = max(run.acceleration, _excess(np.abs(qd - previous) / DT, self.a_max))
            run.velocity = max(run.velocity, _excess(np.abs(qd), robot.v_max))
            previous = qd
            q = robot.integrate(q, qd, DT)
            run.position = max(run.position, _excess(q, robot.q_max), _excess(-q, -robot.q_min))
        run.final = float(self.margins(q)[self.with_ball].min())
        return run


class Run:
    """What one push did: the most any pair went deeper than it started (m), the steps at
    which one went deeper after a step that said nothing, how many steps said softened or
    relaxed, the worst relative excess over each limit, the ball's pairs' least and last
    margins (m)."""

    def __init__(self) -> None:
        self.deeper = 0.0
        self.silent: list[int] = []
        self.said = 0
        self.said_last = False
        self.acceleration = self.velocity = self.position = -np.inf
        self.final = self.closest = np.inf

    def assert_within_limits(self) -> None:
        assert self.acceleration <= LIMIT_TOLERANCE
        assert self.velocity <= LIMIT_TOLERANCE
        assert self.position <= LIMIT_TOLERANCE


def _excess(value: np.ndarray, limit: np.ndarray) -> float:
    """The worst excess of ``value`` over ``limit``, relative to the limit (negative inside)."""
    finite = np.isfinite(limit)
    return float(np.max((value[finite] - limit[finite]) / np.maximum(np.abs(limit[finite]), 1.0)))


_PUSHES: dict[str, Push] = {}


def _push(name: str, **limits: float) -> Push:
    key = f"{name}{sorted(limits.items())}"
    if key not in _PUSHES:
        robot = qpik.robots.BUILTIN[name]()
        _PUSHES[key] = Push(robot.with_limits(**limits) if limits else robot)
    return _PUSHES[key]


DIRECTIONS = {"along x": [1.0, 0.0, 0.0], "from the side": [0.0, 1.0, 0.0], "from above": [0.0, 0.0, -1.0]}


@pytest.mark.parametrize("name", ["ur5e", "panda"])
@pytest.mark.parametrize("direction", ["from the side", "from above"])
def test_a_ball_pushing_in_at_0_2_m_s_is_outrun(name: str, direction: str) -> None:
    """The ball at 0.2 m/s at the tool for 1.5 s, 0.3 m past where it would touch (before
    this, the Panda from above went 34 mm in); no pair goes deeper than it started by more
    than 0.1 mm, the ball did press the arm to its margin, and every command is within its
    limits."""
    push = _push(name)
    run = push.run(DIRECTIONS[direction], 0.2)
    assert run.deeper <= TOLERANCE, f"{run.deeper * 1e3:.3f} mm deeper"
    assert run.closest < 0.005  # not vacuous: the ball did press the arm to its margin
    run.assert_within_limits()


@pytest.mark.parametrize("name", ["ur5e", "panda"])
def test_the_soak_that_found_it(name: str) -> None:
    """``benchmarks/soak.py --collision``'s combination with acceleration limits and a ball
    drifting at up to 0.2 m/s (moved by set_pose alone), to past the steps where the ball
    got in before (UR5e 2.2 mm near step 1860, on relaxed steps that a wrist pair caught
    at full speed began and that let the arm coast; Panda 7.9 mm near step 1790): no
    exception, no pair more than 0.5 mm deeper than it
    started (the UR5e's wrist pair link3–link6, caught at full speed, goes 0.2 mm, said),
    none deeper at all over ten steps that said nothing, the acceleration limits held."""
    report = soak.collision_soak(name, True, "drifting", 1900)
    assert not report.exceptions
    assert report.deeper <= 5e-4, f"{report.deeper * 1e3:.3f} mm deeper"
    assert report.silent <= TOLERANCE
    assert report.acceleration <= 1e-8


@pytest.mark.parametrize("speed", [0.05, 0.1, 0.2, 0.3])
@pytest.mark.parametrize("direction", list(DIRECTIONS))
def test_pushes_at_every_speed_hold_or_say_so(speed: float, direction: str) -> None:
    """The UR5e under a ball at 0.05-0.3 m/s from three sides: never past a limit, never a
    pair deeper than it started after a step that said nothing; the UR5e can retreat at
    all of these speeds, and does."""
    run = _push("ur5e").run(DIRECTIONS[direction], speed)
    run.assert_within_limits()
    assert not run.silent, f"silently deeper at steps {run.silent[:5]}"
    assert run.deeper <= TOLERANCE


@pytest.mark.parametrize("name", ["ur5e", "panda"])
def test_a_ball_that_stops_suddenly(name: str) -> None:
    """A ball at 0.3 m/s that stops dead after 0.5 s: the arm, retreating at its speed,
    brakes within its acceleration limits and keeps the margin."""
    push = _push(name)
    run = push.run(DIRECTIONS["from the side"], 0.3, seconds=1.0, stop=0.5)
    run.assert_within_limits()
    assert not run.silent, f"silently deeper at steps {run.silent[:5]}"
    assert run.deeper <= TOLERANCE
    assert run.final > -TOLERANCE


def test_a_ball_faster_than_the_arm_can_retreat_is_said() -> None:
    """At 0.3 m/s against a UR5e whose joints may turn at 0.1 rad/s, no command within the
    velocity limits keeps the tool's pairs from closing (their fastest retreat
    :math:`\\sum_j |r_j| v_j` is below the ball's speed): the ball goes in, and every step
    that lets a pair go deeper says so; the limits hold all the same."""
    run = _push("ur5e", v_max=0.1).run(DIRECTIONS["from the side"], 0.3, seconds=1.0)
    assert run.deeper > 0.01  # not vacuous: the ball does outrun the arm
    assert run.said > 0
    assert not run.silent, f"silently deeper at steps {run.silent[:5]}"
    run.assert_within_limits()
