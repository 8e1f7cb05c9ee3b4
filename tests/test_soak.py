"""Long hostile runs: no raw exception, no limit excess, every failure followed by a working step.

The short soak runs ``benchmarks/soak.py``'s harness for 10³ steps on every built-in
robot × backend × hierarchy × {with, without acceleration limits}; the regression
run is the 100,000-step UR5e run that once killed the daqp workspace for good.
"""

from __future__ import annotations

import importlib.util
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import qpik
from qpik import constraints as qc

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "soak.py"
_SPEC = importlib.util.spec_from_file_location("qpik_soak", _PATH)
assert _SPEC is not None and _SPEC.loader is not None
soak = importlib.util.module_from_spec(_SPEC)
sys.modules["qpik_soak"] = soak
_SPEC.loader.exec_module(soak)


def _robot_soak(name: str) -> list:
    return [
        report
        for hierarchy in soak.HIERARCHIES
        for accel in (False, True)
        for report in soak.run(name, hierarchy, accel, soak.BACKENDS, steps=1000, seed=1)
    ]


@pytest.fixture(scope="module")
def reports() -> list:
    with ProcessPoolExecutor(max_workers=2) as pool:  # the suite's slowest part: use both cores
        return [r for batch in pool.map(_robot_soak, soak.ROBOTS) for r in batch]


def test_short_soak_drives_every_combination_to_its_limits(reports: list) -> None:
    """Not vacuous, combination by combination: a joint came within 1 mrad (or mm) of a
    position limit, and the rates met their limit (the acceleration limit when there is
    one, which then keeps the velocity limit out of reach on some arms)."""
    for r in reports:
        assert r.position > -1e-3, r
        assert (r.acceleration if r.accel else r.velocity) > -1e-6, r


def test_short_soak_no_raw_exception_and_every_failure_recovers(reports: list) -> None:
    for r in reports:
        assert r.raw == 0, r
        assert r.unrecovered == 0, r


def test_short_soak_never_exceeds_a_limit(reports: list) -> None:
    for r in reports:
        assert max(r.position, r.velocity, r.acceleration) <= 1e-9, r


def test_the_long_hostile_ur5e_run_completes_with_daqp() -> None:
    """The run that killed daqp at step 54,349 (frozen rows of a singular wrist at q5 = 2π)."""
    robot = qpik.robots.ur5e()
    track = qpik.tasks.FrameTask(position_weight=1, orientation_weight=0.3, lm_damping=1e-6)
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-4, priority=1)
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits(), qc.JointAccelerationLimits(a_max=10)]
    controller = qpik.Controller(robot, [track, posture], limits)
    rng = np.random.default_rng(3)
    q, previous, dt = robot.q_neutral.copy(), np.zeros(6), 0.004
    worst = np.full(3, -np.inf)
    for k in range(100_000):
        if k % 250 == 0:
            T = robot.fk(rng.uniform(robot.q_min, robot.q_max)) if rng.random() < 0.6 else robot.fk(q)
            if rng.random() < 0.4:
                T[:3, 3] += rng.normal(0, 1, 3)
            track.set_target(T)
        qd = controller.step(q, dt)
        q = robot.integrate(q, qd, dt)
        worst = np.maximum(
            worst,
            [
                np.max(np.maximum(q - robot.q_max, robot.q_min - q)),
                np.max(np.abs(qd) - robot.v_max),
                np.max(np.abs(qd - previous) / dt - 10),
            ],
        )
        previous = qd
    assert np.all(worst <= 1e-9), worst
    assert np.all(worst > -1e-6), worst  # not vacuous: every kind of limit was reached
