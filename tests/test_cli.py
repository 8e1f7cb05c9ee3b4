"""The command line as a person uses it: the issue's reproductions, run as a user runs
``qpik`` (a subprocess, a pipe, Ctrl-C) or through ``main``."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from qpik.cli import main
from qpik.demos.circle import _solve_times

_BRANCHING_URDF = """<?xml version="1.0"?>
<robot name="fork">
  <link name="base"/><link name="left"/><link name="right"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="left"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
  <joint name="j2" type="revolute"><parent link="base"/><child link="right"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
</robot>
"""


def _qpik(*argv: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "qpik.cli", *argv], capture_output=True, text=True, timeout=timeout
    )


def _one_error_line(run: Any) -> str:
    err = run.stderr if hasattr(run, "stderr") else run.err
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("qpik: "), err
    return str(lines[0])


def test_a_port_out_of_range_is_one_line_not_a_hang() -> None:
    """It printed a thread's traceback (``bind(): port must be 0-65535``), ignored
    ``--seconds`` and hung until killed."""
    run = _qpik("view", "ur5e", "--port", "99999", "--seconds", "3", timeout=60)
    assert run.returncode == 2 and "--port" in _one_error_line(run) and run.stdout == ""


def test_a_closed_pipe_ends_the_command_quietly(tmp_path: Path) -> None:
    """``qpik demo | head -3`` ended in a BrokenPipeError traceback."""
    demo = subprocess.Popen(
        [sys.executable, "-m", "qpik.cli", "demo", "--steps", "20", "--plot", str(tmp_path / "demo.png")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert demo.stdout is not None and demo.stderr is not None
    head = [demo.stdout.readline() for _ in range(3)]
    demo.stdout.close()  # as head does: the plot's line comes later, into the closed pipe
    assert demo.wait(timeout=120) in (0, 141)
    assert demo.stderr.read() == "" and head[0].startswith("ur5e tracks a circle")


def _as_in_a_terminal() -> None:
    """Ctrl-C's signal as a terminal delivers it: a suite started in the background by a
    shell without job control (``make test &``) ignores SIGINT, its children inherit that,
    and Python then installs no KeyboardInterrupt for it at all."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_stops_the_viewer_quietly() -> None:
    pytest.importorskip("viser")
    view = subprocess.Popen(
        [sys.executable, "-m", "qpik.cli", "view", "planar_2link", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_as_in_a_terminal,
    )
    assert view.stdout is not None and view.stderr is not None
    while not (line := view.stdout.readline()).startswith("qpik view:"):
        assert line, view.stderr.read()
    view.send_signal(signal.SIGINT)
    assert view.wait(timeout=60) == 0
    assert "Traceback" not in view.stderr.read()


def test_ctrl_c_ends_a_demo_quietly() -> None:
    demo = subprocess.Popen(
        [sys.executable, "-m", "qpik.cli", "demo", "--steps", "100000000", "--plot", ""],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_as_in_a_terminal,
    )
    time.sleep(4.0)  # well into the run (importing qpik takes well under a second)
    demo.send_signal(signal.SIGINT)
    out, err = demo.communicate(timeout=60)
    assert demo.returncode == 130 and err == "" and out == ""


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["demo", "--scene", "obstacle", "--robot", "ur5e"], "--robot is for the circle scene"),
        (["demo", "--scene", "obstacle", "--solver", "osqp"], "--solver is for the circle scene"),
        (["demo", "--mpc", "--robot", "panda"], "--robot is for the circle scene"),
        (["demo", "--mpc", "--scene", "circle"], "--mpc runs a scene of its own"),
        (["demo", "--package-dir", ".", "--plot", ""], "reads the kinematics only"),
        (["ik", "ur5e", "--xyz", "nan", "0.2", "0.3"], "--xyz: 'nan' is not a finite number"),
        (["ik", "ur5e", "--xyz", "0.4", "0.2", "inf"], "--xyz: 'inf' is not a finite number"),
        (["ik", "ur5e", "--xyz", "0.4", "0.2", "0.3", "--timeout", "0"], "--timeout must be > 0"),
        (["ik", "ur5e", "--xyz", "0.4", "0.2", "0.3", "--timeout", "soon"], "'soon' is not a number"),
        (["ik", "ur5e", "--xyz", "0.4", "0.2", "0.3", "--restarts", "-1"], "--restarts must be >= 0"),
        (["info", "panda", "--q", "0", "0", "0", "0", "0", "0", "nan"], "'nan' is not a finite number"),
        (["view", "ur5e", "--seconds", "nan"], "--seconds: 'nan' is not a finite number"),
        (["demo", "--plot", "demo.unknown"], "cannot save the plot as 'unknown'"),
        (["demo", "--mpc", "--steps", "10", "--plot", ""], "--steps must be >= 31 for --mpc"),
    ],
)
def test_an_option_that_does_not_apply_says_so(
    argv: list[str], words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """``demo --scene obstacle --robot ur5e`` ran the Panda without a word, and ``qpik ik ur5e
    --xyz nan 0.2 0.3`` printed "NOT solved"."""
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and words in _one_error_line(captured)


def test_the_mpc_demo_runs_the_steps_asked_for(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``qpik demo --mpc --steps 50`` ignored ``--steps``."""
    from qpik.demos import mpc as mpc_demo

    run_square, asked = mpc_demo.run_square, []

    def counted(laps: float = 1.0, **options: Any) -> Any:
        runs = run_square(laps=laps, **options)
        asked.append(len(runs[1].t))
        return runs

    monkeypatch.setattr(mpc_demo, "run_square", counted)
    assert main(["demo", "--mpc", "--steps", "50", "--plot", ""]) == 0
    assert asked == [50] and "MPC" in capsys.readouterr().out


def test_a_backend_that_cannot_time_its_solve_says_n_a(capsys: pytest.CaptureFixture[str]) -> None:
    """``--solver qpoases`` reported a 0.0 µs solve time. The report tells apart a backend
    that cannot time its solves, a run in which no step needed a backend (every level's
    minimiser met its bounds, as on the demo's circle) and timed solves (the private
    formatter is called for the cases the demo does not reach)."""
    assert main(["demo", "--solver", "qpoases", "--steps", "20", "--plot", ""]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "backend solve time" in x)
    assert "n/a" in line and "0.0" not in line
    assert main(["demo", "--solver", "daqp", "--steps", "20", "--plot", ""]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "backend solve time" in x)
    assert "does not time" not in line
    called = np.array([0, 3, 0, 5])
    none = _solve_times(np.zeros(4), np.zeros(4))
    assert "n/a" in none and "no step" in none
    assert "does not time" in _solve_times(np.zeros(4), called)
    timed = _solve_times(np.array([0.0, 2e-6, 0.0, 4e-6]), called)
    assert "3.0 /" in timed and "µs" in timed and "2 of 4 steps" in timed


def test_a_missing_tip_is_asked_for_in_the_commands_words(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The error for a missing ``--tip`` said "pass tip=" (Python's words)."""
    urdf = tmp_path / "fork.urdf"
    urdf.write_text(_BRANCHING_URDF)
    assert main(["info", str(urdf)]) == 2
    line = _one_error_line(capsys.readouterr())
    assert "--tip LINK" in line and "tip=" not in line and "'left', 'right'" in line
    assert main(["info", str(urdf), "--tip", "left"]) == 0


def test_info_prints_the_orientation_in_plain_degrees(capsys: pytest.CaptureFixture[str]) -> None:
    """``qpik info`` printed the tool's orientation as ``[1.8e+02 9.9e-16 -4.5e+01] deg``."""
    for robot in ("ur5e", "panda"):
        assert main(["info", robot]) == 0
        out = capsys.readouterr().out
        pose = next(x for x in out.splitlines() if " rpy " in x)
        assert "e+" not in pose and "e-" not in pose and "-0.0" not in pose
    assert main(["info", "panda"]) == 0
    assert "rpy [180.0 0.0 -45.0] deg" in capsys.readouterr().out


# no clock in an IK test: a restart budget instead of the default 5 ms (a loaded machine
# would otherwise decide how many restarts run)
_NO_CLOCK = ["--timeout", "none", "--restarts", "20"]


def test_ik_reports_the_solve_alone(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["ik", "ur5e", "--xyz", "0.4", "0.2", "0.3", *_NO_CLOCK]) == 0
    out = capsys.readouterr().out
    assert out.startswith("ur5e, dls: solved in ") and "restarts" in out


@pytest.mark.parametrize("restarts", [0, 3])
def test_ik_makes_the_restarts_asked_for(restarts: int, capsys: pytest.CaptureFixture[str]) -> None:
    """Without a clock, an unreachable target (3 m from the UR5e's base) takes every
    restart ``--restarts`` allows, and no more."""
    argv = ["ik", "ur5e", "--xyz", "3", "0", "0", "--timeout", "none", "--restarts", str(restarts)]
    assert main(argv) == 1
    out = capsys.readouterr().out
    assert "NOT solved" in out and f" {restarts} restarts" in out
