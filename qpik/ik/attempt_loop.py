"""An IK attempt's whole loop in C: the compiled iteration called from a C loop, so one
attempt is one call from Python.

Called from Python through CasADi's buffers, an iteration costs more in the call and
the loop around it (the tests and the copy of the next q) than in its arithmetic, so
a 10-iteration solve spent more than half its time outside the arithmetic. Here the
loop of :meth:`qpik.ik.iteration.IterativeMethod.attempt` is written once more in C
(``native/attempt_loop.c``, package data), compiled beside CasADi's generated code for
the iteration, with the same tests in the same order (converged, then out of
iterations, stalled or past the deadline), so both give the same q bit for bit
(tested). The deadline is a ``time.perf_counter`` value: on Linux both read
``CLOCK_MONOTONIC``. Without a C compiler :func:`native_loop` returns None and the
Python loop runs.
"""

from __future__ import annotations

import ctypes
import sys

import casadi as ca
import numpy as np

from qpik._checks import RIGID_TOL
from qpik.compiled import compiler, generated_source, loaded_library, native_source


class Workspace:
    """One float64 buffer for an iteration and its loop: the iteration's inputs ``q``
    (n), ``T`` (16), ``lo``, ``hi`` (n each), ``mu`` (1), then the loop's settings
    (tol, stalled, max_iterations, deadline) and its outputs (p, R, converged), so that
    the C loop takes a single pointer. ``inputs`` are the five input views, for
    :class:`qpik.compiled.CompiledFunction` to bind."""

    def __init__(self, n: int) -> None:
        sizes = {"Q": n, "TARGET": 16, "LO": n, "HI": n, "MU": 1, "SETTINGS": 4, "OUT": 3}
        self.offsets: dict[str, int] = {}
        end = 0
        for name, size in sizes.items():
            self.offsets[name] = end
            end += size
        self.data = np.zeros(end)
        views = [self.data[self.offsets[key] : self.offsets[key] + sizes[key]] for key in sizes]
        self.inputs: list[np.ndarray | None] = list(views[:5])
        self._settings, self._out = views[5], views[6]
        self.address = self.data.ctypes.data

    def settings(self, tol: float, stalled: float, max_iterations: int, deadline: float) -> None:
        s = self._settings
        s[0], s[1], s[2], s[3] = tol, stalled, max_iterations, deadline

    def result(self) -> tuple[bool, float, float]:
        """``(converged, p, R)`` of the last attempt."""
        out = self._out
        return bool(out[2]), float(out[0]), float(out[1])


def native_loop(function: ca.Function, workspace: Workspace) -> ctypes._CFuncPtr | None:  # type: ignore[name-defined]
    """The C loop around ``function`` (inputs q, T, lo, hi, mu; outputs q, mu, p, R, step, rigid,
    as :class:`qpik.ik.iteration.IterativeMethod` builds it), called with
    ``workspace.address``; None without a compiler or off Linux (where
    ``perf_counter`` may not read ``CLOCK_MONOTONIC``)."""
    if compiler() is None or not sys.platform.startswith("linux"):
        return None
    sizes = {
        "NQ": workspace.offsets["TARGET"],
        "SZ_ARG": function.sz_arg(),
        "SZ_RES": function.sz_res(),
        "SZ_IW": function.sz_iw(),
        "SZ_W": function.sz_w(),
        "ITERATION": function.name(),
        "RIGID2": repr(RIGID_TOL**2),
        **workspace.offsets,
    }
    defines = "".join(f"#define {key} {value}\n" for key, value in sizes.items())
    source = generated_source(function) + defines + native_source("qpik.ik", "attempt_loop.c")
    library = loaded_library(f"{function.name()}_loop", source, ())
    if library is None:
        return None
    attempt = library.qpik_ik_attempt
    attempt.restype = ctypes.c_long
    attempt.argtypes = (ctypes.c_void_p,)
    return attempt
