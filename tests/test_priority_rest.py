"""A target out of reach: strict priorities come to rest where the weighted set-up does.

Every built-in robot, a target 3 m from its neutral tip in four directions, and three
set-ups of the README's tracking + posture pair: all at priority 0 (weighted), the posture
at priority 1, and the posture at 1 with a damping task at 2. The arm gets as close as it
can (within 1 mm of the closest it comes); from 3 s after that on, no joint rate may change
sign (counted above :data:`STILL`), and wherever the weighted set-up rests
(:math:`|\\dot q| <` :data:`REST`) the strict ones rest too. Where the weighted set-up itself
still creeps no set-up is held to rest: its Levenberg–Marquardt damping
:math:`\\mu\\ell\\|W^{1/2}e\\|` stays large at an unreachable target, and slows the
redundant arms' self-motion towards the posture (the Panda and the iiwa14, target to the
side) and the PUMA's singular wrist, which turns its fourth and sixth joints against each
other for many seconds.

A target drifting out of reach (the last test) must not set any set-up chattering.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

import qpik
from qpik import constraints as qc

DT = 0.01
STEPS = 700
SETTLE = 300  # steps after the arm is as close as it gets
REST = 1e-3  # rad/s
STILL = 1e-6  # rad/s: rates below this are rounding, their sign means nothing
DRIFT_STEPS = 1000
FLIPS = 3  # sign changes in a second of drift: a rate passing through zero now and then
SETUPS = ("weighted", "posture at 1", "posture at 1, damping at 2")


def _directions(robot: qpik.Robot) -> dict[str, np.ndarray]:
    """Out (from the base through the tip, horizontally), to the side, up and down."""
    tip = robot.fk(robot.q_neutral)[:3, 3]
    out = np.array([tip[0], tip[1], 0.0])
    out = out / np.linalg.norm(out) if np.linalg.norm(out) > 1e-6 else np.array([1.0, 0.0, 0.0])
    side = np.cross([0.0, 0.0, 1.0], out)
    return {"out": out, "side": side, "up": np.array([0.0, 0.0, 1.0]), "down": np.array([0.0, 0.0, -1.0])}


def _controller(robot: qpik.Robot, setup: str) -> tuple[qpik.Controller, qpik.tasks.FrameTask]:
    """The README's tracking + posture pair in ``setup``, position and velocity limits, daqp."""
    track = qpik.tasks.FrameTask(position_weight=1.0, orientation_weight=0.5)
    posture = qpik.tasks.PostureTask(robot.q_neutral, weight=1e-3, priority=0 if setup == "weighted" else 1)
    tasks: list[qpik.tasks.Task] = [track, posture]
    if "damping" in setup:
        tasks.append(qpik.tasks.DampingTask(weight=1e-3, priority=2))
    limits = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    return qpik.Controller(robot, tasks, limits, solver="daqp"), track


def _run(
    robot: qpik.Robot, setup: str, target: Callable[[int], np.ndarray], steps: int = STEPS
) -> tuple[np.ndarray, np.ndarray]:
    """The commands and the hand's distance from the target (``target(k)`` at step k)."""
    controller, track = _controller(robot, setup)
    q = robot.q_neutral.copy()
    rates, distances = np.empty((steps, robot.n)), np.empty(steps)
    for k in range(steps):
        T = target(k)
        track.set_target(T)
        rates[k] = controller.step(q, DT)
        q = robot.integrate(q, rates[k], DT)
        distances[k] = np.linalg.norm(robot.fk(q)[:3, 3] - T[:3, 3])
    return rates, distances


def _away(
    robot: qpik.Robot, direction: np.ndarray, speed: float, distance: float = 0.0
) -> Callable[[int], np.ndarray]:
    """The neutral hand pose moved ``distance`` (m) along ``direction``, then ``speed`` (m/s) on."""
    T0 = robot.fk(robot.q_neutral)

    def target(k: int) -> np.ndarray:
        T = T0.copy()
        T[:3, 3] += (distance + speed * k * DT) * direction
        return T

    return target


def _settled(rates: np.ndarray, distances: np.ndarray) -> np.ndarray:
    """The rates from SETTLE steps after the hand first came within 1 mm of its closest."""
    close = int(np.argmax(distances <= distances.min() + 1e-3))
    return rates[min(close + SETTLE, STEPS - 100) :]


def _flips(rates: np.ndarray) -> np.ndarray:
    """For each step after the first, how many joints' rates, above STILL before and after,
    changed sign."""
    signs = np.where(np.abs(rates) > STILL, np.sign(rates), 0.0)
    return np.sum(signs[1:] * signs[:-1] < 0, axis=1)


def _sign_changes(rates: np.ndarray) -> int:
    """Sign changes of the joint rates (see :func:`_flips`)."""
    return int(_flips(rates).sum())


@pytest.mark.parametrize("name", list(qpik.robots.BUILTIN))
def test_out_of_reach_strict_priorities_rest_where_the_weighted_rest(name: str) -> None:
    robot = qpik.robots.BUILTIN[name]()
    failures = []
    for where, direction in _directions(robot).items():
        far = _away(robot, direction, 0.0, 3.0)
        settled = {setup: _settled(*_run(robot, setup, far)) for setup in SETUPS}
        weighted_rests = np.abs(settled["weighted"]).max() < REST
        for setup, rates in settled.items():
            changes, fastest = _sign_changes(rates), float(np.abs(rates).max())
            if changes:
                failures.append(f"{where}, {setup}: {changes} sign changes (up to {fastest:.2g} rad/s)")
            elif weighted_rests and fastest >= REST:
                failures.append(f"{where}, {setup}: {fastest:.2g} rad/s where the weighted set-up rests")
    assert not failures, "; ".join(failures)


@pytest.mark.parametrize("name", list(qpik.robots.BUILTIN))
def test_a_target_drifting_out_of_reach_does_not_chatter(name: str) -> None:
    """The neutral hand pose moving outward at 5 cm/s for 10 s: once it has left the reach
    (the hand 5 mm behind it), no second holds more than FLIPS sign changes. With a damping
    of :math:`\\mu\\,e^TWe`, too small while the target is only just out of reach, the
    posture at priority 1 had the UR5e, the Panda and the iiwa14 flip 300–450 times a
    second between their velocity limits."""
    robot = qpik.robots.BUILTIN[name]()
    drifting = _away(robot, _directions(robot)["out"], 0.05)
    failures = []
    for setup in SETUPS:
        rates, distances = _run(robot, setup, drifting, DRIFT_STEPS)
        behind = distances > 5e-3
        left = int(np.argmax(behind)) if behind.any() else DRIFT_STEPS
        flips = _flips(rates)[max(left - 1, 0) :]
        worst = max((int(flips[k : k + 100].sum()) for k in range(0, flips.size, 10)), default=0)
        if worst > FLIPS:
            failures.append(
                f"{setup}: {worst} sign changes in a second (up to {np.abs(rates[left:]).max():.2g} rad/s)"
            )
    assert not failures, "; ".join(failures)
