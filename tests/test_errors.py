"""Every error path of the robot API raises the documented, named error."""

from __future__ import annotations

import numpy as np
import pytest

import qpik


@pytest.fixture(scope="module")
def robot() -> qpik.Robot:
    return qpik.robots.ur5e()


@pytest.mark.parametrize(
    "q",
    [
        np.full(6, np.nan),
        np.array([0, 0, np.inf, 0, 0, 0]),
        np.zeros(5),
        np.zeros((6, 1)),
        [0, 0, 0],
        "abc",
        None,
        [0, 0, 0, 0, 0, -np.inf],
    ],
)
def test_bad_joint_vectors_raise(robot: qpik.Robot, q: object) -> None:
    for call in (robot.fk, robot.jacobian, robot.fk_jacobian):
        with pytest.raises(qpik.InvalidInputError, match="q"):
            call(q)  # type: ignore[arg-type]


def test_huge_but_finite_q_is_not_mistaken_for_nan(robot: qpik.Robot) -> None:
    q = np.array([1e308, 1e308, 0, 0, 0, 0])  # sum overflows to inf, values are finite
    assert np.all(np.isfinite(robot.fk(q)))


def test_unknown_frame_lists_the_known_ones(robot: qpik.Robot) -> None:
    with pytest.raises(qpik.FrameNotFoundError) as info:
        robot.fk(robot.q_neutral, "tool0")
    assert isinstance(info.value, KeyError)
    assert "'tool0'" in str(info.value) and "link3" in str(info.value)
    with pytest.raises(KeyError):
        robot.jacobian(robot.q_neutral, "wrist")


def test_integrate_checks_its_arguments(robot: qpik.Robot) -> None:
    q = robot.q_neutral
    for dt in (0.0, -0.01, np.nan, "fast"):
        with pytest.raises(qpik.InvalidInputError, match="dt"):
            robot.integrate(q, np.zeros(6), dt)  # type: ignore[arg-type]
    with pytest.raises(qpik.InvalidInputError, match="qd"):
        robot.integrate(q, np.full(6, np.nan), 0.01)
    with pytest.raises(qpik.InvalidInputError, match="qd must have shape"):
        robot.integrate(q, np.zeros(7), 0.01)


def test_error_hierarchy() -> None:
    assert issubclass(qpik.InvalidInputError, ValueError)
    assert issubclass(qpik.InvalidInputError, qpik.QpikError)
    assert issubclass(qpik.FrameNotFoundError, KeyError)
    assert issubclass(qpik.InfeasibleError, qpik.QpikError)
    assert issubclass(qpik.SolverError, qpik.QpikError)


def test_bad_planar_parameters() -> None:
    with pytest.raises(qpik.InvalidInputError, match="l1"):
        qpik.robots.planar_2link(l1=-1.0)
    with pytest.raises(qpik.InvalidInputError, match="n must be a positive integer"):
        qpik.robots.planar_chain(0)
    with pytest.raises(qpik.InvalidInputError, match="link_length"):
        qpik.robots.planar_chain(3, link_length=float("inf"))
