"""The command line on a real URDF whose meshes live elsewhere: ``--package-dir``, and a
missing mesh as one warning line (never a traceback), run as a user runs ``qpik``."""

from __future__ import annotations

import importlib.metadata
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest


def _qpik(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "qpik.cli", *argv], capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def share() -> Path:
    """The folder that holds the ``example-robot-data`` package."""
    try:
        data = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (the dev extra)")
    return Path(str(data.locate_file("cmeel.prefix/share")))


@pytest.fixture
def lone_urdf(share: Path, tmp_path: Path) -> Path:
    """The UR10's URDF alone, away from its package: its meshes are not found by themselves."""
    path = tmp_path / "ur10_robot.urdf"
    shutil.copy(share / "example-robot-data/robots/ur_description/urdf/ur10_robot.urdf", path)
    return path


def test_info_finds_the_meshes_through_package_dir(lone_urdf: Path, share: Path) -> None:
    run = _qpik(
        "info",
        str(lone_urdf),
        "--tip",
        "tool0",
        "--package-dir",
        "/nonexistent-first",
        "--package-dir",
        str(share),
    )
    assert run.returncode == 2 and run.stderr == "qpik: --package-dir '/nonexistent-first' is not a folder\n"
    run = _qpik("info", str(lone_urdf), "--tip", "tool0", "--package-dir", str(share))
    assert run.returncode == 0 and run.stderr == ""
    assert "ur10: 6 joints" in run.stdout and "collision model: 7 shapes (Mesh × 7)" in run.stdout


def test_a_missing_mesh_is_one_warning_line_and_the_command_goes_on(lone_urdf: Path) -> None:
    info = _qpik("info", str(lone_urdf), "--tip", "tool0")
    assert info.returncode == 0 and "ur10: 6 joints" in info.stdout
    (line,) = info.stderr.splitlines()
    assert (
        line.startswith("qpik: warning: ur10_robot.urdf: 7 collision mesh file(s)")
        and "--package-dir" in line
    )
    assert "base.stl" in line and "wrist3.stl" in line
    assert "links without their meshes (not loaded): base_link, shoulder_link" in info.stdout

    no_clock = ("--timeout", "none", "--restarts", "20")  # a restart budget, not wall time
    ik = _qpik("ik", str(lone_urdf), "--tip", "tool0", "--xyz", "0.6", "0.2", "0.4", *no_clock)
    assert ik.returncode == 0 and ik.stderr == "" and "solved" in ik.stdout  # kinematics only: no word

    pytest.importorskip("viser")
    view = _qpik("view", str(lone_urdf), "--tip", "tool0", "--obstacle", "--seconds", "0.5", "--port", "0")
    warning, error = view.stderr.splitlines()  # collision avoidance refuses the arm with holes
    assert view.returncode == 2 and "Traceback" not in view.stderr
    assert warning.startswith("qpik: warning: ") and error.startswith(
        "qpik: ur10_robot.urdf: the collision meshes of links base_link"
    )
    assert "forearm.stl" in error and "--package-dir DIR" in error
    python_words = re.compile(r"package_dirs|\btip=|\brobot\.[a-z_]+\(")  # not the command's words
    assert python_words.search(view.stderr) is None and python_words.search(info.stderr) is None


def test_package_dir_is_for_urdf_files() -> None:
    run = _qpik("info", "panda", "--package-dir", ".")
    assert run.returncode == 2 and run.stderr.startswith("qpik: --package-dir is for URDF files")
