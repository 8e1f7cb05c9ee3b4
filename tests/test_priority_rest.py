"""A target out of reach: strict priorities come to rest where the weighted set-up does.

Every built-in robot, a target 3 m from its neutral tip in four directions, and three
set-ups of the README's tracking + posture pair: all at priority 0 (weighted), the posture
at priority 1, and the posture at 1 with a damping task at 2. The arm gets as close as it
can (within 1 mm of the closest it comes); from 3 s after that on, no joint rate may change
sign (counted above :data:`STILL`), and wherever the weighted set-up rests
(:math:`|\\dot q| <` :data:`REST`) the strict ones rest too. Where the weighted set-up itself
still creeps (its Levenberg–Marquardt damping :math:`\\mu e^TWe` stays large at an
unreachable target and slows the last approach; the PUMA's wrist, singular, turns its
fourth and sixth joints against each other for many seconds) no set-up is held to rest.
"""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik import constraints as qc

DT = 0.01
STEPS = 700
SETTLE = 300  # steps after the arm is as close as it gets
REST = 1e-3  # rad/s
STILL = 1e-6  # rad/s: rates below this are rounding, their sign means nothing
SETUPS = ("weighted", "posture at 1", "posture at 1, damping at 2")


def _directions(robot: qpik.Robot) -> dict[str, np.ndarray]:
    """Out (from the base through the tip, horizontally), to the side, up and down."""
    tip = robot.fk(robot.q_neutral)[:3, 3]
    out = np.array([tip[0], tip[1], 0.0])
    out = out / np.linalg.norm(out) if np.linalg.norm(out) > 1e-6 else np.array([1.0, 0.0, 0.0])
    side = np.cross([0.0, 0.0, 1.0], out)
    return {"out": out, "side": side, "up": np.array([0.0, 0.0, 1.0]), "down": np.array([0.0, 0.0, -1.0])}


def _run(robot: qpik.Robot, direction: np.ndarray, setup: str) -> tuple[np.ndarray, np.ndarray]:
    """The commands and the hand's distance from the target over STEPS steps."""
    track = qpik.tasks.FrameTask(position_weight=1.0, orientation_weight=0.5)
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3, priority=0 if setup == "weighted" else 1)
    tasks: list[qpik.tasks.Task] = [track, posture]
    if "damping" in setup:
        tasks.append(qpik.tasks.DampingTask(weight=1e-3, priority=2))
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    controller = qpik.Controller(robot, tasks, limits, solver="daqp")
    q = robot.q_neutral.copy()
    target = robot.fk(q)
    target[:3, 3] += 3.0 * direction
    track.set_target(target)
    rates, distances = np.empty((STEPS, robot.n)), np.empty(STEPS)
    for k in range(STEPS):
        rates[k] = controller.step(q, DT)
        q = robot.integrate(q, rates[k], DT)
        distances[k] = np.linalg.norm(robot.fk(q)[:3, 3] - target[:3, 3])
    return rates, distances


def _settled(rates: np.ndarray, distances: np.ndarray) -> np.ndarray:
    """The rates from SETTLE steps after the hand first came within 1 mm of its closest."""
    close = int(np.argmax(distances <= distances.min() + 1e-3))
    return rates[min(close + SETTLE, STEPS - 100) :]


def _sign_changes(rates: np.ndarray) -> int:
    """Steps at which a joint's rate, above STILL before and after, changed sign."""
    signs = np.where(np.abs(rates) > STILL, np.sign(rates), 0.0)
    return int(np.sum(signs[1:] * signs[:-1] < 0))


@pytest.mark.parametrize("name", list(qpik.robots.BUILTIN))
def test_out_of_reach_strict_priorities_rest_where_the_weighted_rest(name: str) -> None:
    robot = qpik.robots.BUILTIN[name]()
    failures = []
    for where, direction in _directions(robot).items():
        settled = {setup: _settled(*_run(robot, direction, setup)) for setup in SETUPS}
        weighted_rests = np.abs(settled["weighted"]).max() < REST
        for setup, rates in settled.items():
            changes, fastest = _sign_changes(rates), float(np.abs(rates).max())
            if changes:
                failures.append(f"{where}, {setup}: {changes} sign changes (up to {fastest:.2g} rad/s)")
            elif weighted_rests and fastest >= REST:
                failures.append(f"{where}, {setup}: {fastest:.2g} rad/s where the weighted set-up rests")
    assert not failures, "; ".join(failures)
