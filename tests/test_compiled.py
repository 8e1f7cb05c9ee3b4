"""Compiled and virtual-machine evaluation agree; the on-disk cache is reused."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import qpik
from qpik.compiled import CompiledFunction, dense_function
from tests.conftest import requires_compiler


def _function() -> ca.Function:
    x = ca.SX.sym("x", 3)
    return dense_function(
        "demo", [x], {"matrix": ca.vertcat(ca.horzcat(x[0], x[1]), ca.horzcat(x[2], 1.0)), "sine": ca.sin(x)}
    )


def test_buffers_hold_row_major_outputs() -> None:
    f = CompiledFunction(_function(), jit=False)
    f.inputs[0][...] = [1.0, 2.0, 3.0]
    f()
    np.testing.assert_array_equal(f.outputs["matrix"], [[1.0, 2.0], [3.0, 1.0]])
    np.testing.assert_allclose(f.outputs["sine"][:, 0], np.sin([1.0, 2.0, 3.0]))


@requires_compiler
def test_compiled_and_vm_agree(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("QPIK_CACHE_DIR", str(tmp_path))
    chain = qpik.robots.panda().symbolic
    function = dense_function(
        "panda_tool", [chain.q], {"pose": chain.pose("tool"), "jacobian": chain.jacobian("tool")}
    )
    vm, compiled = CompiledFunction(function, jit=False), CompiledFunction(function, jit=True)
    assert vm.mode == "vm"
    assert compiled.mode == "compiled"
    assert len(list(tmp_path.glob("panda_tool_*.so"))) == 1
    for q in np.random.default_rng(0).uniform(-2, 2, (10, 7)):
        vm.inputs[0][...] = q
        compiled.inputs[0][...] = q
        vm()
        compiled()
        for name in ("pose", "jacobian"):
            np.testing.assert_allclose(compiled.outputs[name], vm.outputs[name], atol=1e-14)
    again = CompiledFunction(function, jit=True)  # loads the cached library
    assert again.mode == "compiled"
    assert len(list(tmp_path.glob("panda_tool_*.so"))) == 1


@pytest.mark.filterwarnings("ignore::qpik.exceptions.CacheWarning")  # said once: tests/test_cache.py
def test_without_a_compiler_falls_back_to_the_vm(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("QPIK_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setenv("PATH", str(tmp_path))
    assert CompiledFunction(_function()).mode == "vm"
    monkeypatch.setenv("QPIK_JIT", "0")
    assert CompiledFunction(_function()).mode == "vm"


@pytest.mark.filterwarnings("ignore::qpik.exceptions.CacheWarning")
def test_a_failing_compiler_falls_back_to_the_vm(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    fake = tmp_path / "cc"
    fake.write_text("#!/bin/sh\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("QPIK_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", str(fake))
    f = CompiledFunction(_function())
    assert f.mode == "vm"
    f.inputs[0][...] = 0.5
    f()
    np.testing.assert_allclose(f.outputs["sine"][:, 0], np.sin([0.5] * 3))


def test_robot_without_jit_gives_the_same_numbers() -> None:
    robot = qpik.robots.iiwa14()
    vm = qpik.Robot(robot.joints, robot.steps, name="iiwa_vm", jit=False)
    q = robot.q_neutral + 0.2
    np.testing.assert_allclose(vm.fk(q), robot.fk(q), atol=1e-14)
    np.testing.assert_allclose(vm.jacobian(q), robot.jacobian(q), atol=1e-14)
    assert vm._evaluators["tool"].run.mode == "vm"  # private: no public view says which code ran


@requires_compiler
def test_compiled_fmax_and_fmin_keep_c99s_nan_and_infinity_rules(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The generated code's inline fmax/fmin (qpik.compiled) against numpy's, which follow
    C99: a NaN argument yields the other one; infinities order as numbers."""
    monkeypatch.setenv("QPIK_CACHE_DIR", str(tmp_path))
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    function = CompiledFunction(
        dense_function("minmax", [x, y], {"max": ca.fmax(x, y), "min": ca.fmin(x, y)})
    )
    assert function.mode == "compiled"
    values = [np.nan, -np.inf, -1.5, 0.0, 2.0, np.inf]
    for a in values:
        for b in values:
            function.inputs[0][...], function.inputs[1][...] = a, b
            function()
            np.testing.assert_equal(function.outputs["max"][0, 0], np.fmax(a, b))
            np.testing.assert_equal(function.outputs["min"][0, 0], np.fmin(a, b))
