"""A fuzz test of the command line: random combinations of every documented option, each
with at least one bad value (out of range, NaN, wrong count, missing files, unknown
names), never print a traceback, run nothing and exit with status 2 after one line of
error in the command's words (warnings before it are lines of their own)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from qpik.cli import main

CASES = 240
_PYTHON_WORDS = re.compile(r"Traceback|package_dirs|\btip=|\brobot\.[a-z_]+\(|unexpected \w+Error")


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """Robot files a person might pass by mistake."""
    folder = tmp_path_factory.mktemp("cli")
    (folder / "garbage.urdf").write_text("not xml at all <<<")
    (folder / "empty.urdf").write_text("")
    (folder / "folder.urdf").mkdir()
    (folder / "one_link.urdf").write_text('<robot name="r"><link name="a"/></robot>')
    (folder / "wrong.xacro").write_text(
        '<robot name="x" xmlns:xacro="http://www.ros.org/wiki/xacro">'
        '<xacro:include filename="nowhere.xacro"/></robot>'
    )
    return {name: str(folder / name) for name in ("garbage.urdf", "empty.urdf", "folder.urdf")} | {
        "one_link.urdf": str(folder / "one_link.urdf"),
        "wrong.xacro": str(folder / "wrong.xacro"),
    }


def _options(files: dict[str, str]) -> dict[str, dict[str, tuple[list[list[str]], list[list[str]]]]]:
    """For each command, each option's (good values, bad values), each value a list of words."""
    number_bad = [["nan"], ["inf"], ["-inf"], ["1e999"], ["abc"], [""], ["0x1g"]]
    robots_bad = [
        ["ur10"],
        ["planar_chain:x"],
        ["planar_chain:0"],
        ["/nonexistent/arm.urdf"],
        *([path] for path in files.values()),
    ]
    urdf = {
        "--tip": ([], [["nowhere"]]),  # a built-in robot has its own tip: any --tip is bad
        "--package-dir": ([], [["/nonexistent"], ["."]]),
    }
    return {
        "info": {
            "robot": ([["ur5e"], ["planar_2link"]], robots_bad),
            **urdf,
            "--q": ([], [["1"], ["0", "0", "nan"], ["x"], [], ["0"] * 9]),
        },
        "demo": {
            "--scene": ([["circle"]], [["square"], [""], ["obstacle", "--robot", "ur5e"]]),
            "--mpc": ([], [["--scene", "circle"], ["--robot", "panda"]]),
            "--robot": ([["planar_2link"]], robots_bad),
            "--tip": ([], [["nowhere"]]),
            "--package-dir": ([], [["."], ["/nonexistent"]]),
            "--solver": ([["daqp"], ["osqp"]], [["cplex"], ["qpsolvers:nothing"], [""]]),
            "--steps": ([["3"]], [["0"], ["-3"], ["1.5"], ["nan"], ["many"], []]),
            "--plot": ([[""]], [["/nonexistent/x.png"], ["plot.unknown"], []]),
        },
        "ik": {
            "robot": ([["ur5e"]], robots_bad),
            **urdf,
            "--xyz": ([["0.4", "0.1", "0.3"]], [["nan", "0", "0"], ["1", "2"], ["0", "0", "inf"], []]),
            "--rpy": ([["0", "0", "0"]], [["0", "nan", "0"], ["1"], ["a", "b", "c"]]),
            "--method": ([["dls"], ["qp"]], [["gauss"], [""]]),
            "--frame": ([["tool"]], [["nowhere"]]),
            "--timeout": ([["none"], ["0.01"]], [["0"], ["-1"], ["nan"], ["inf"], ["soon"], []]),
            "--restarts": ([["0"], ["20"]], [["-1"], ["1.5"], ["many"], []]),
        },
        "view": {
            "robot": ([["planar_2link"]], robots_bad),
            **urdf,
            "--port": ([["0"]], [["-1"], ["65536"], ["99999"], ["http"], ["nan"], []]),
            "--obstacle": ([[]], []),
            "--seconds": (
                [["0.1"]],
                [["0"], ["-1"], ["nan"], ["inf"], ["soon"], *number_bad[4:]],
            ),
        },
    }


def _argv(rng: np.random.Generator, options: dict[str, tuple[list[list[str]], list[list[str]]]]) -> list[str]:
    """One command line: some options with good values, at least one with a bad value."""
    names = list(options)
    with_bad = [name for name in names if options[name][1]]
    chosen_bad = set(rng.choice(with_bad, size=rng.integers(1, min(3, len(with_bad)) + 1), replace=False))
    words: list[str] = []
    positional: list[str] = []
    for name in rng.permutation(names):
        good, bad = options[name]
        if name in chosen_bad:
            value = bad[rng.integers(len(bad))]
        elif good and rng.random() < 0.6:
            value = good[rng.integers(len(good))]
        else:
            continue
        if name == "robot":
            positional = value
        elif name == "--mpc":
            words += ["--mpc", *value]
        else:
            words += [name, *value]
    if not positional and "robot" in options and rng.random() < 0.9:
        positional = options["robot"][0][0]  # required by ik: left out only sometimes
    return positional + words


def test_bad_command_lines_never_trace_back_and_exit_2(
    files: dict[str, str], capsys: pytest.CaptureFixture[str]
) -> None:
    catalogue = _options(files)
    rng = np.random.default_rng(21)
    for _ in range(CASES):
        command = list(catalogue)[rng.integers(len(catalogue))]
        argv = [command, *_argv(rng, catalogue[command])]
        status = main(argv)
        captured = capsys.readouterr()
        lines = captured.err.strip().splitlines()
        context = f"qpik {' '.join(argv)}\n{captured.err}"
        assert status == 2, context
        assert captured.out == "", context  # nothing ran
        assert lines and all(line.startswith("qpik: ") for line in lines), context
        assert [line for line in lines if not line.startswith("qpik: warning: ")] == lines[-1:], context
        assert _PYTHON_WORDS.search(captured.err) is None, context


def test_the_fuzzers_catalogue_names_every_documented_option() -> None:
    """Every option ``--help`` documents is fuzzed (hidden ones, which a command refuses, too)."""
    from qpik.cli import _parser

    parser = _parser()
    commands = next(a for a in parser._actions if a.dest == "command").choices
    catalogue = _options({"x": "x"})
    for name, command in commands.items():
        if name == "robots":
            continue
        documented = {o for a in command._actions for o in a.option_strings if o not in ("-h", "--help")}
        documented |= {a.dest for a in command._actions if not a.option_strings}
        assert documented == set(catalogue[name]), name


def test_documented_files_that_are_not_robots_are_named(files: dict[str, str], tmp_path: Path) -> None:
    for path in files.values():
        assert main(["info", path]) == 2
