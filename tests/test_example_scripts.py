"""Every script in ``examples/`` as a user runs it: ``--help`` says what it does and does
nothing else; a run writes its figure where ``--plot`` says and nothing anywhere else,
and what it prints bears out its claim (the direction and rough size of each number the
README's table and the script's docstring quote, not their wording)."""

from __future__ import annotations

import itertools
import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import a_figure

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted(p.name for p in (ROOT / "examples").glob("*.py"))


def _run(script: str, arguments: list[str], folder: Path) -> subprocess.CompletedProcess[str]:
    """``examples/script`` run headless in ``folder``, its temporary directory inside it."""
    temporary = folder / "tmp"
    temporary.mkdir(exist_ok=True)
    return subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), *arguments],
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
        cwd=folder,
        env={**os.environ, "MPLBACKEND": "Agg", "TMPDIR": str(temporary)},
    )


def _written(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


@pytest.mark.parametrize("script", SCRIPTS)
def test_help_says_what_the_script_does_and_runs_nothing(script: str, tmp_path: Path) -> None:
    result = _run(script, ["--help"], tmp_path)
    assert result.stdout.startswith("usage: ") and result.stderr == ""
    assert "saved to" not in result.stdout and _written(tmp_path) == []


def _numbers(pattern: str, text: str) -> list[float]:
    """Every match of ``pattern``'s groups in ``text``, as floats, in order."""
    found = re.findall(pattern, text)
    assert found, f"{pattern!r} not in the output:\n{text}"
    return [float(x) for match in found for x in (match if isinstance(match, tuple) else (match,))]


def _avoid_obstacle(out: str) -> None:
    """1 cm from the box and from itself at every step; the free targets reached."""
    box, itself = (
        _numbers(r"closest to the box:\s+([\d.]+) mm", out)[0],
        _numbers(r"itself:\s+([\d.]+) mm", out)[0],
    )
    assert box >= 10.0 - 0.1 and itself >= 10.0 - 0.1
    ends = _numbers(r"([\d.]+) mm", out.split("end of each target:")[1].splitlines()[0])
    nearest = _numbers(r"([\d.]+) mm", out.split("IK solution puts the hand:")[1].splitlines()[0])
    assert ends[0] < 1.0 and ends[2] < 1.0 and len(nearest) == len(ends)
    for k, end in enumerate(ends, start=1):  # a target not reached is said to be in reach or not
        assert end < 1.0 or f"target {k} is {'within' if nearest[k - 1] < 1.0 else 'out of'} reach" in out


def _mpc_preview(out: str) -> None:
    """The preview: RMS error at most 0.8× the per-step controller's, the largest no larger."""
    (rms_c, max_c), (rms_m, max_m) = (
        _numbers(rf"{label}\s+([\d.]+)mm\s+([\d.]+)mm", out)
        for label in ("per-step controller", "horizon 20")
    )
    assert rms_m <= 0.8 * rms_c and max_m <= max_c


def _mujoco(out: str) -> None:
    assert _numbers(r"RMS ([\d.]+) mm", out)[0] < 1.0  # the simulated hand on a 10 cm circle


def _direct_search(out: str) -> None:
    """From one start, direct search converges about as often as damped least squares, in
    several times its iterations; with restarts damped least squares solves nearly all."""
    success = {
        (line.split("|")[1].strip()[:6], line.split("|")[2].strip()): float(line.split("|")[3])
        for line in out.splitlines()
        if line.startswith(("| direct", "| damped"))
    }
    assert abs(success["direct", "one descent"] - success["damped", "one descent"]) <= 25.0
    assert success["damped", "up to 20 restarts"] >= 95.0
    assert _numbers(r"takes direct search ([\d.]+)× the iterations", out)[0] >= 3.0


def _self_motion(out: str) -> None:
    """The elbow swings by centimetres while the hand stays within microns."""
    assert _numbers(r"elbow moved up to ([\d.]+) cm", out)[0] >= 10.0
    moved, turned = _numbers(r"hand moved at most ([\d.]+) µm and turned ([\d.]+) µrad", out)
    assert moved < 50.0 and turned < 50.0


def _rmrc_inverse(out: str) -> None:
    """J⁻¹ blows up at the edge of the workspace, the damped J⁺ stays bounded; the Panda's 6×7
    J has no inverse, and J⁺ delivers the twist."""
    inverse, damped = _numbers(r"largest joint rate\s+([\d.]+) rad/s", out)
    assert inverse >= 5 * damped
    assert "LinAlgError" in out and max(_numbers(r"‖Jq̇ − ẋ‖ = ([\d.e+-]+)", out)) < 1e-12


def _puma_wrist(out: str) -> None:
    """det J_rot = −sin θ5; near θ5 = 0 J⁻¹'s rates are 1/sin θ5 large, the damped ones bounded."""
    assert _numbers(r"largest gap ([\d.e+-]+)", out)[0] < 1e-12
    inverse, damped, svd = _numbers(r"largest joint rate\s+([\d.e+-]+) rad/s", out)
    assert inverse >= 100 * max(damped, svd)


def _pseudo_inverses(out: str) -> None:
    """Moore–Penrose grows without bound as the arm stretches; the damped one stays under
    ‖ẋ‖/(2√λ) (the bound printed, 0.1/(2√0.001) m/s)."""
    moore_penrose = _numbers(r"Moore–Penrose\s+\|\s+([\d.e+-]+)", out)[0]
    damped = _numbers(r"damped \(λ = [\d.]+\)\s+\|\s+([\d.e+-]+)", out)[0]
    bound = _numbers(r"‖ẋ‖/\(2√λ\) = ([\d.]+)", out)[0]
    assert abs(bound - 0.1 / (2 * np.sqrt(1e-3))) < 1e-3 and damped <= bound and moore_penrose >= 100 * damped


def _iterated_jacobian(out: str) -> None:
    """The notes' iteration converges quadratically; along the circle iterating removes the
    Euler step's error."""
    steps = _numbers(r"([\d.]+e[+-]\d+)", out.split("‖Δq‖ =")[1].splitlines()[0])
    assert steps[-1] < 1e-12
    tail = [(b, a) for a, b in itertools.pairwise(steps) if a < 0.1]  # once close
    assert tail and all(b <= 10 * a**2 for b, a in tail)
    euler, iterated = _numbers(r"largest position error ([\d.e+-]+) mm", out)
    assert euler > 0.1 and iterated < 1e-9


def _error_correction(out: str) -> None:
    """The error shrinks as 1/γ."""
    rows = [
        _numbers(r"\|\s+([\d.]+) \|\s+([\d.]+) \|", line)
        for line in out.splitlines()
        if re.match(r"\|\s+\d+ \|", line)
    ]
    gains, largest = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
    assert np.all(np.diff(largest) < 0)
    scaled = (gains * largest)[gains >= 5]  # ~ constant where γ dominates the step's own error
    assert scaled.max() <= 2 * scaled.min()


def _qp_limits_drift(out: str) -> None:
    """The drift term keeps the QP on its path; the elbow limit holds where the circle needs more."""
    feed_forward, with_drift = _numbers(r"largest tip error\s+([\d.]+) mm", out)
    assert with_drift <= 0.1 * feed_forward
    limit, needed, without, held = _numbers(
        r"θ2 ≤ ([\d.]+) rad \(the circle needs ([\d.]+)\): without the constraint the elbow reaches "
        r"([\d.]+) rad; with it ([\d.]+) rad",
        out,
    )
    assert without >= needed - 0.01 > limit and held <= limit + 1e-6


def _euler_drift(out: str) -> None:
    """Open-loop RMRC drifts off the circle in proportion to the step."""
    dt, error = (
        np.array(_numbers(r"Δt =\s+(\d+) ms: position error after each lap ([\d.]+)", out)).reshape(-1, 2).T
    )
    ratio = (error / error[0]) / (dt / dt[0])
    assert np.all(np.abs(ratio - 1.0) < 0.3)


def _manipulability(out: str) -> None:
    """w = l1 l2 |sin θ2| for the two-link arm (l1 = l2 = 1): 1 at θ2 = π/2, 0 stretched and folded."""
    assert _numbers(r"largest gap ([\d.e+-]+)", out)[0] < 1e-12
    w = _numbers(r"w = ([\d.e+-]+),", out)
    assert abs(w[1] - 1.0) < 1e-9 and w[0] < 1e-12 and w[2] < 1e-12


def _reachability(out: str) -> None:
    assert 50.0 < _numbers(r"([\d.]+) % reached", out)[0] < 100.0  # the corners of the slice are out of reach


def _track_circle(out: str) -> None:
    """The UR5e tracks the circle to well under a millimetre, within its velocity limits."""
    assert _numbers(r"RMS ([\d.]+) mm", out)[0] < 0.1
    assert _numbers(r"peak joint speed: ([\d.]+) %", out)[0] <= 100.0
    assert "2 priority levels" in out


def _unreachable(out: str) -> None:
    """Out of reach, qpik comes to rest (no sign flip in the last second); undamped, it chatters."""
    rows = {
        line.split("|")[1].strip(): [float(x) for x in line.split("|")[2:6]]
        for line in out.splitlines()
        if line.startswith("| qpik")
    }
    assert rows["qpik (default)"][3] == 0 and rows["qpik (default)"][2] < 0.05
    assert rows["qpik, lm_damping=0"][3] > 100


CLAIMS: dict[str, Callable[[str], None]] = {
    "avoid_obstacle.py": _avoid_obstacle,
    "mpc_preview.py": _mpc_preview,
    "mujoco_closed_loop.py": _mujoco,
    "notes_2_direct_search.py": _direct_search,
    "notes_3_0_1_self_motion.py": _self_motion,
    "notes_3_rmrc_inverse.py": _rmrc_inverse,
    "notes_4_2_puma_wrist.py": _puma_wrist,
    "notes_4_3_pseudo_inverses.py": _pseudo_inverses,
    "notes_4_4_1_iterated_jacobian.py": _iterated_jacobian,
    "notes_4_4_2_error_correction.py": _error_correction,
    "notes_4_4_3_qp_limits_drift.py": _qp_limits_drift,
    "notes_4_4_euler_drift.py": _euler_drift,
    "notes_4_manipulability.py": _manipulability,
    "reachability_map.py": _reachability,
    "track_circle.py": _track_circle,
    "unreachable_target.py": _unreachable,
}


def test_every_example_has_its_claim_checked() -> None:
    assert sorted(CLAIMS) == SCRIPTS


@pytest.mark.parametrize("script", SCRIPTS)
def test_an_example_writes_where_it_is_told_and_bears_out_its_claim(script: str, tmp_path: Path) -> None:
    if script == "mujoco_closed_loop.py":
        pytest.importorskip("mujoco")
    options = _run(script, ["--help"], tmp_path).stdout
    arguments = ["--quick"] if "--quick" in options else []  # a smaller case of the same claim
    figure = tmp_path / "out" / "figure.png"
    if "--plot" in options:
        figure.parent.mkdir()
        arguments += ["--plot", str(figure)]
    result = _run(script, arguments, tmp_path)
    CLAIMS[script](result.stdout)
    assert _written(tmp_path) == (["out/figure.png"] if "--plot" in options else [])
    if "--plot" in options:
        assert a_figure(figure)


@pytest.mark.parametrize("actuators", ["velocity", "position"])
def test_mujoco_in_the_loop_tracks_on_the_measured_state(actuators: str, tmp_path: Path) -> None:
    """Either kind of actuator: the simulated hand on its circle, and qpik's fk of the
    simulated q is MuJoCo's own site."""
    pytest.importorskip("mujoco")
    out = _run("mujoco_closed_loop.py", ["--quick", "--actuators", actuators], tmp_path).stdout
    _mujoco(out)
    assert _numbers(r"MuJoCo's own site: (\S+) m", out)[0] < 1e-9
