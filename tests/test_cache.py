"""A compile cache that cannot hurt: whatever its folder holds, every later process works.

Each case damages the libraries of a warm cache (truncated, empty, garbage, built for
another machine, without or with a forged record) or makes the folder unwritable, then
runs a fresh process on it: that process must compute the right kinematics in compiled
code and say so once; the process after it must say nothing. Processes run in
subprocesses, so that a crash (a truncated library mapped into memory faults) fails a
test instead of the suite.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import shutil
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import qpik
from qpik import cache
from qpik.compiled import CompiledFunction, dense_function
from qpik.exceptions import CacheWarning
from tests.conftest import requires_compiler

pytestmark = requires_compiler

# the mode of the evaluator that answered (compiled or CasADi's VM) has no public view:
# the probe reads it privately, as that is what a damaged cache must not change
_PROBE = """
import json, sys, warnings
import qpik
robot = qpik.robots.planar_2link()
pose = robot.fk([0.3, -0.7])
print(json.dumps({"pose": pose.tolist(), "mode": robot._evaluators[None].run.mode}))
"""
_Q = [0.3, -0.7]
_ELF_MACHINE = 18  # offset of e_machine in an ELF header
_AARCH64 = 183


def _run(cache: Path, read_only: bool = False, env: dict[str, str] | None = None) -> tuple[dict, list[str]]:
    """The probe's result in a fresh process on ``cache``, and its cache warnings (lines of
    stderr). ``read_only``: the process may not write into folders it does not own the
    permission bits of (root's override of them dropped)."""
    run = subprocess.run(
        [sys.executable, "-c", _PROBE],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "QPIK_CACHE_DIR": str(cache), **(env or {})},
        preexec_fn=_without_override if read_only else None,
    )
    assert run.returncode == 0, f"rc {run.returncode}: {run.stderr[-3000:]}"
    warnings = [line for line in run.stderr.splitlines() if "CacheWarning" in line]
    assert "Traceback" not in run.stderr, run.stderr
    return json.loads(run.stdout), warnings


def _without_override() -> None:
    """In the child, before it runs Python: drop root's right to ignore permission bits, so
    that a folder's mode 555 holds for it too (nothing to do for another user)."""
    if os.geteuid() == 0:
        libc = ctypes.CDLL(None, use_errno=True)
        for capability in (1, 2, 3):  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH, CAP_FOWNER
            libc.prctl(24, capability, 0, 0, 0)  # PR_CAPBSET_DROP


@pytest.fixture(scope="module")
def warm(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A cache holding the probe's libraries."""
    folder = tmp_path_factory.mktemp("warm")
    result, warnings = _run(folder)
    assert result["mode"] == "compiled" and warnings == []
    return folder


@pytest.fixture(scope="module")
def expected() -> np.ndarray:
    return qpik.robots.planar_2link().fk(_Q)


def _libraries(folder: Path) -> list[Path]:
    found = sorted(folder.glob("*.so"))
    assert found
    return found


def _record(library: Path) -> Path:
    return library.with_name(library.name + ".record")


def _forge_record(library: Path) -> None:
    """A record that matches whatever the file holds now (as if it had been built so)."""
    data = library.read_bytes()
    _record(library).write_text(f"{len(data)} {hashlib.sha256(data).hexdigest()}\n")


def _truncate(fraction: float, forge: bool = False) -> Callable[[Path], None]:
    def damage(library: Path) -> None:
        data = library.read_bytes()
        library.write_bytes(data[: int(fraction * len(data))])
        if forge:
            _forge_record(library)

    return damage


def _garbage(forge: bool) -> Callable[[Path], None]:
    def damage(library: Path) -> None:
        size = library.stat().st_size
        library.write_bytes(np.random.default_rng(size).bytes(size))
        if forge:
            _forge_record(library)

    return damage


def _foreign(library: Path) -> None:
    """The same library claiming another machine (aarch64), with a record that matches it."""
    data = bytearray(library.read_bytes())
    data[_ELF_MACHINE : _ELF_MACHINE + 2] = _AARCH64.to_bytes(2, "little")
    library.write_bytes(bytes(data))
    _forge_record(library)


def _no_record(library: Path) -> None:
    _record(library).unlink()


def _bad_record(library: Path) -> None:
    _record(library).write_bytes(b"\x00\xff not a record")


def _folder_in_its_place(library: Path) -> None:
    library.unlink()
    library.mkdir()
    (library / "x").write_text("")


# each group damages the cache's libraries one way each (the probe's robot has five)
DAMAGES = {
    "truncated": [
        _truncate(0.10),
        _truncate(0.40),
        _truncate(0.75),
        _truncate(0.75, forge=True),  # a record that matches: the ELF check catches it
        _truncate(0.98, forge=True),
    ],
    "empty or garbage": [_truncate(0.0), _truncate(0.0, forge=True), _garbage(False), _garbage(True)],
    "foreign or without a record": [_foreign, _no_record, _bad_record],
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_damaged_libraries_are_rebuilt_and_said_once(
    damage: str, warm: Path, expected: np.ndarray, tmp_path: Path
) -> None:
    cache = tmp_path / "cache"
    shutil.copytree(warm, cache)
    libraries = _libraries(cache)
    assert len(libraries) >= len(DAMAGES[damage])
    for harm, library in zip(DAMAGES[damage], libraries, strict=False):
        harm(library)
    result, warnings = _run(cache)
    assert result["mode"] == "compiled"
    np.testing.assert_array_equal(result["pose"], expected)
    assert len(warnings) == 1 and "damaged" in warnings[0] and "rebuilt" in warnings[0], warnings
    again, warnings = _run(cache)  # the rebuilt libraries load without a word
    assert again["mode"] == "compiled" and warnings == []
    np.testing.assert_array_equal(again["pose"], expected)
    for library in libraries:  # each one matches its record again
        _, digest = _record(library).read_text().split()
        assert hashlib.sha256(library.read_bytes()).hexdigest() == digest


def test_a_folder_where_a_library_should_be_is_worked_around(
    warm: Path, expected: np.ndarray, tmp_path: Path
) -> None:
    cache = tmp_path / "cache"
    shutil.copytree(warm, cache)
    for library in _libraries(cache):
        _folder_in_its_place(library)
    for _ in range(2):  # the folders stay: every process works around them, saying so once
        result, warnings = _run(cache)
        assert result["mode"] == "compiled"
        np.testing.assert_array_equal(result["pose"], expected)
        causes = {
            "damaged" if "damaged" in w else "unwritable" if "cannot write" in w else w for w in warnings
        }
        assert len(causes) == len(warnings) and causes <= {"damaged", "unwritable"}, warnings


def test_a_read_only_cache_that_holds_the_libraries_is_used_silently(
    warm: Path, expected: np.ndarray, tmp_path: Path
) -> None:
    cache = tmp_path / "cache"
    shutil.copytree(warm, cache)
    cache.chmod(0o555)
    try:
        result, warnings = _run(cache, read_only=True)
    finally:
        cache.chmod(0o755)
    assert result["mode"] == "compiled" and warnings == []
    np.testing.assert_array_equal(result["pose"], expected)


@pytest.mark.parametrize("where", ["read-only folder", "below a file"])
def test_an_unwritable_cache_warns_once_and_compiles_into_a_private_one(
    where: str, expected: np.ndarray, tmp_path: Path
) -> None:
    if where == "read-only folder":
        cache = tmp_path / "cache"
        cache.mkdir(mode=0o555)
    else:
        (tmp_path / "file").write_text("")
        cache = tmp_path / "file" / "cache"
    try:
        result, warnings = _run(cache, read_only=True)
    finally:
        if cache.is_dir():
            cache.chmod(0o755)
    assert result["mode"] == "compiled"  # not CasADi's virtual machine
    np.testing.assert_array_equal(result["pose"], expected)
    assert len(warnings) == 1 and "cannot write the compile cache" in warnings[0], warnings
    assert "private temporary cache" in warnings[0]


def test_libraries_are_written_with_their_records_and_no_leftovers(warm: Path) -> None:
    for library in _libraries(warm):
        size, digest = _record(library).read_text().split()
        data = library.read_bytes()
        assert int(size) == len(data) and digest == hashlib.sha256(data).hexdigest()
    assert not list(warm.glob(".*.tmp"))  # temporary files were renamed into place


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="ELF libraries")
def test_a_truncated_library_is_never_mapped() -> None:
    """The check that keeps a truncated library (with a record that matches it) from being
    loaded, in process: its segments reach past the end of the file."""
    from qpik.cache import _elf_incomplete

    own = Path(sys.executable).resolve().read_bytes()  # an ELF file too, on Linux
    assert _elf_incomplete(own) is None
    assert _elf_incomplete(own[: len(own) // 2]) is not None
    assert _elf_incomplete(b"") is not None and _elf_incomplete(b"\x7fELF" + bytes(60)) is not None


@pytest.fixture
def unsaid(monkeypatch: pytest.MonkeyPatch) -> None:
    """This process has said nothing about the cache yet."""
    monkeypatch.setattr(cache, "_said", set())


def test_no_compiler_means_the_virtual_machine_said_once(
    unsaid: None, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv("QPIK_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.warns(CacheWarning, match="no C compiler found"):
        assert CompiledFunction(_function("a")).mode == "vm"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert CompiledFunction(_function("b")).mode == "vm"  # once is enough
        monkeypatch.setattr(cache, "_said", set())
        monkeypatch.setenv("QPIK_JIT", "0")  # asked for: nothing to say
        assert CompiledFunction(_function("c")).mode == "vm"


def test_a_failing_compiler_is_said_once_with_its_words(
    unsaid: None, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    fake = tmp_path / "cc"
    fake.write_text("#!/bin/sh\necho 'cc: fatal error: out of memory' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("QPIK_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", str(fake))
    with pytest.warns(CacheWarning, match="out of memory"):
        assert CompiledFunction(_function("d")).mode == "vm"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert CompiledFunction(_function("e")).mode == "vm"


def _function(name: str) -> ca.Function:
    x = ca.SX.sym("x", 2)
    return dense_function(f"cache_{name}", [x], {"y": ca.sin(x)})
