"""Shared fixtures: every built-in robot, random joint vectors inside the limits."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik.compiled import compiler

requires_compiler = pytest.mark.skipif(compiler() is None, reason="no C compiler: CasADi's VM is used")

BUILTIN_NAMES = [*qpik.robots.BUILTIN, "planar_chain"]


def make_robot(name: str) -> qpik.Robot:
    if name == "planar_chain":
        return qpik.robots.planar_chain(5)
    return qpik.robots.BUILTIN[name]()


@pytest.fixture(scope="session", params=BUILTIN_NAMES)
def builtin_robot(request: pytest.FixtureRequest) -> qpik.Robot:
    return make_robot(request.param)


def random_q(robot: qpik.Robot, rng: np.random.Generator) -> np.ndarray:
    """A joint vector inside the limits (±π where a joint has none)."""
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    return rng.uniform(lo, hi)
