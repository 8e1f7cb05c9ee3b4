"""Shared fixtures: every built-in robot, random joint vectors inside the limits, backends
registered for one test, whether a saved figure is a drawn image; Hypothesis runs the
same examples every time."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

import qpik
from qpik.compiled import compiler
from qpik.solvers import QPSolver, register_backend, unregister_backend

# a failure is the code's, not the draw's: the examples are derived from each test's name
settings.register_profile("qpik", derandomize=True, deadline=None, print_blob=True)
settings.load_profile("qpik")

RegisterBackend = Callable[[str, Callable[[], QPSolver]], str]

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


def a_figure(path: Path) -> bool:
    """``path`` is an image with something drawn on it (not a blank or broken file)."""
    import matplotlib.image  # the plot extra: only the tests of figures need it

    pixels = matplotlib.image.imread(path)
    return bool(pixels.ndim == 3 and min(pixels.shape[:2]) >= 200 and np.ptp(pixels[..., :3]) > 0.5)


@pytest.fixture
def registered_backend() -> Iterator[RegisterBackend]:
    """``registered_backend(name, factory)`` registers a QP backend for this test only."""
    names: list[str] = []

    def register(name: str, factory: Callable[[], QPSolver]) -> str:
        register_backend(name, factory)
        names.append(name)
        return name

    yield register
    for name in names:
        unregister_backend(name)
