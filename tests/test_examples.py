"""The demo, the report and the examples run and say what happened."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import qpik
from qpik.cli import main
from qpik.demos.circle import run_circle
from tests.conftest import a_figure


def test_demo_prints_the_table_and_saves_the_plot(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    plot = tmp_path / "demo.png"
    assert main(["demo", "--steps", "150", "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    for line in (
        "tracking error RMS",
        "tracking error max",
        "peak joint speed / its limit",
        "closest approach to a joint limit",
        "step time median / p99",
    ):
        assert line in out
    assert a_figure(plot)


@pytest.mark.parametrize("solver", ["osqp", "qpsolvers:quadprog"])
def test_demo_on_other_robots_and_solvers(solver: str, capsys: pytest.CaptureFixture) -> None:
    assert main(["demo", "--robot", "panda", "--solver", solver, "--steps", "50", "--plot", ""]) == 0
    assert f"with '{solver}'" in capsys.readouterr().out


def test_demo_run_tracks_the_circle_within_limits() -> None:
    robot = qpik.robots.ur5e()
    run = run_circle(robot, steps=400)
    assert np.sqrt(np.mean(run.error**2)) < 2e-4  # m
    assert np.all(np.abs(run.qd) <= robot.v_max + 1e-9)
    assert np.all((run.q >= robot.q_min) & (run.q <= robot.q_max))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["demo", "--robot", "ur10"], "unknown robot 'ur10'; built-in robots: planar_2link, puma560"),
        (["demo", "--solver", "cplex", "--steps", "5", "--plot", ""], "unknown solver 'cplex'"),
        (["info", "panda", "--q", "0", "0", "0"], "--q needs 7 values for panda, got 3"),
        (["demo", "--robot", "planar_chain:x"], "planar_chain takes a number of links"),
        (["demo", "--plot", "/nonexistent/x.png"], "there is no folder '/nonexistent'"),
        (["info", "/nonexistent/arm.urdf"], "no URDF file"),
        (["info", "panda", "--tip", "tool"], "--tip is for URDF files"),
        (["demo", "--steps", "0", "--plot", ""], "--steps must be >= 1"),
        (["ik", "panda", "--xyz", "0.3", "0", "0.5", "--frame", "nowhere"], "nowhere"),
    ],
)
def test_a_bad_argument_is_one_line_and_a_nonzero_exit(
    argv: list[str], message: str, capsys: pytest.CaptureFixture
) -> None:
    """Each of these printed a raw traceback (the missing plot folder only after the whole
    demo had run); now one line on stderr, exit status 2, and nothing run."""
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("qpik: ") and message in lines[0]


def test_the_command_line_from_a_shell(tmp_path: Path) -> None:
    """``qpik robots``, ``qpik info`` on a URDF path, ``--help`` with examples: run as a user would."""

    def qpik_command(*argv: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "qpik.cli", *argv], capture_output=True, text=True, timeout=300
        )

    listing = qpik_command("robots")
    assert listing.returncode == 0
    for name in (*qpik.robots.BUILTIN, "planar_chain:N"):
        assert name in listing.stdout
    assert "none (pass a_max)" in listing.stdout  # the arms whose makers publish no acceleration limits
    urdf = tmp_path / "panda.urdf"
    urdf.write_text(qpik.robots.panda().to_urdf())
    info = qpik_command("info", str(urdf), "--tip", "tool")
    assert info.returncode == 0 and "panda: 7 joints" in info.stdout and "joint limits" in info.stdout
    # the arm from its URDF tracks about as well as the built-in one it was written from (it
    # starts elsewhere: a URDF says nothing of the built-in arm's neutral configuration)
    runs = [
        qpik_command("demo", "--robot", robot, *tip, "--steps", "60", "--plot", "")
        for robot, tip in ((str(urdf), ["--tip", "tool"]), ("panda", []))
    ]
    assert all(run.returncode == 0 for run in runs)
    errors = [
        [float(x) for x in re.findall(r"tracking error (?:RMS|max)\s+([\d.]+) mm", run.stdout)]
        for run in runs
    ]
    assert len(errors[0]) == 2 and errors[0][1] < 0.5  # mm, on a 10 cm circle
    assert np.all(np.array(errors[0]) <= 1.5 * np.array(errors[1]))
    assert "examples:" in qpik_command("--help").stdout
    bad = qpik_command("info", "panda", "--q", "1")
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and bad.stderr.count("\n") == 1


def test_info_reports_dh_table_and_singular_directions(capsys: pytest.CaptureFixture) -> None:
    assert main(["info", "planar_2link", "--q", "0.3", "0.0"]) == 0
    out = capsys.readouterr().out
    assert "standard DH table" in out and "cannot move along" in out


def test_obstacle_scene_holds_the_distance_and_saves_the_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    plot = tmp_path / "obstacle.png"
    assert main(["demo", "--scene", "obstacle", "--steps", "400", "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    box, itself = (
        float(re.search(rf"closest to {what}:\s+([\d.]+) mm", out).group(1)) for what in ("the box", "itself")
    )  # type: ignore[union-attr]
    assert box >= 10.0 - 0.1 and itself >= 10.0 - 0.1  # mm: the constraint's 1 cm
    assert a_figure(plot)


def test_obstacle_example_reaches_the_free_targets() -> None:
    from qpik.demos.obstacle import run_obstacle

    run = run_obstacle(steps_per_target=300)
    assert run.to_box.min() >= run.min_distance - 1e-4 and run.to_self.min() >= run.min_distance - 1e-4
    ends = run.error.reshape(4, -1)[:, -1]
    assert ends[0] < 1e-3 and ends[2] < 1e-3  # the free targets are reached
    assert run.to_box.min() < run.min_distance + 1e-3  # and the box was pressed against
    # every target can be reached keeping the distance (a collision-free IK solution exists),
    # so a target the controller ends far from is one it could not find its way to
    assert np.all(run.reachable <= 1e-3)


def test_mpc_demo_and_ik_from_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    plot = tmp_path / "mpc.png"
    assert main(["demo", "--mpc", "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    # the README's claim, in direction and rough size: RMS 8.1 -> 2.8 mm, largest 17.4 -> 13.4 mm
    (rms_c, max_c), (rms_m, max_m) = (
        [float(x) for x in re.search(rf"{label}\s+([\d.]+)mm\s+([\d.]+)mm", out).groups()]  # type: ignore[union-attr]
        for label in ("per-step controller", "MPC, horizon 20")
    )
    assert rms_m <= 0.5 * rms_c and max_m <= 0.85 * max_c
    assert a_figure(plot)
    no_clock = ["--timeout", "none", "--restarts", "20"]  # a restart budget, not 5 ms of wall time
    assert main(["ik", "ur5e", "--xyz", "0.4", "0.2", "0.3", *no_clock]) == 0
    assert "solved" in capsys.readouterr().out
    assert main(["ik", "ur5e", "--xyz", "3", "0", "0", *no_clock]) == 1
    assert "NOT solved" in capsys.readouterr().out
