r"""DAQP's C interface driven from one small compiled call per solve.

The ``daqp.Model`` wrapper converts and checks every array on each ``update`` and
builds a result dictionary on each ``solve``, and qpik stacks the bounds and rows for
it in numpy; for the small QPs of an arm that costs several times the solve proper.
:class:`NativeDaqp` instead keeps DAQP's ``DAQPProblem`` aimed at its own stacked
buffers and the QP's arrays, and one C function (``native/daqp_driver.c``, compiled
once and cached, as the problems are) stacks the bounds, clamps the rows' infinite
bounds to DAQP's 1e30, refreshes DAQP's factorisation (``daqp_update_ldp``) and solves
(``daqp_solve``): one call, through a CasADi buffer as the compiled problems are
called (cheaper than ctypes once other code has run between steps).

DAQP's entry points are taken by address from DAQP compiled from qpik's copy of its
sources (:mod:`qpik.solvers.daqp_build`, the build an export compiles too), or, without
a compiler, from the library the ``daqp`` package ships; nothing links against it. The
``DAQPProblem`` and ``DAQPResult`` layouts are written out below (DAQP's ``include/types.h`` and
``include/api.h``), and the workspace is opaque (zeroed, larger than DAQP's, filled by
DAQP). The daqp package's library carries its debug information, from which
``tests/test_daqp_layout.py`` reads DAQP's own layouts and compares them with these;
at run time :func:`available` also solves two QPs with known minimisers through them
once per process. Without a compiler, or when that check fails, qpik drives DAQP
through ``daqp.Model``.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable

import casadi as ca
import numpy as np

from qpik.compiled import C_TYPES, CompiledFunction, c_interface, native_source, shared_library
from qpik.solvers.base import QP
from qpik.solvers.daqp_build import shared_daqp

EQUALITY = 5  # DAQP's sense flags ACTIVE | IMMUTABLE
_WORKSPACE_BYTES = 1 << 14  # more than DAQP's DAQPWorkspace (a few hundred bytes)

_UPDATE_ALL = 1 | 2 | 4 | 8  # DAQP_UPDATE_Rinv | _M | _v | _d: H, rows, f and bounds changed


class _Problem(ctypes.Structure):
    _fields_ = [
        ("n", ctypes.c_int),
        ("m", ctypes.c_int),
        ("ms", ctypes.c_int),
        ("H", ctypes.c_void_p),
        ("f", ctypes.c_void_p),
        ("A", ctypes.c_void_p),
        ("bupper", ctypes.c_void_p),
        ("blower", ctypes.c_void_p),
        ("sense", ctypes.c_void_p),
        ("break_points", ctypes.c_void_p),
        ("nh", ctypes.c_int),
        ("problem_type", ctypes.c_int),
    ]


class _Settings(ctypes.Structure):
    """DAQP's ``DAQPSettings`` (``include/types.h``), read and written only once
    :func:`_settings_of` has checked the defaults at their places."""

    _fields_ = [
        *((name, ctypes.c_double) for name in ("primal_tol", "dual_tol", "zero_tol", "pivot_tol")),
        ("progress_tol", ctypes.c_double),
        ("cycle_tol", ctypes.c_int),
        ("iter_limit", ctypes.c_int),
        *((name, ctypes.c_double) for name in ("fval_bound", "eps_prox", "eta_prox", "rho_soft")),
        *((name, ctypes.c_double) for name in ("rel_subopt", "abs_subopt", "sing_tol", "refactor_tol")),
        ("time_limit", ctypes.c_double),
    ]


def _settings_of(work: ctypes.Array[ctypes.c_char]) -> _Settings | None:
    """The settings DAQP allocated into a zeroed workspace (its one nonzero word, the pointer
    ``allocate_daqp_settings`` wrote), or None when that word or the defaults it points to
    are not where :class:`_Settings` expects them."""
    words = np.array((ctypes.c_uint64 * (ctypes.sizeof(work) // 8)).from_buffer(work))
    written = np.flatnonzero(words)
    if written.size != 1:
        return None
    settings = _Settings.from_address(int(words[written[0]]))
    defaults = (settings.primal_tol, settings.cycle_tol, settings.iter_limit, settings.fval_bound)
    return settings if defaults == (1e-6, 10, 10000, 1e30) else None


class _Result(ctypes.Structure):
    _fields_ = [
        ("x", ctypes.c_void_p),
        ("lam", ctypes.c_void_p),
        ("fval", ctypes.c_double),
        ("soft_slack", ctypes.c_double),
        ("exitflag", ctypes.c_int),
        ("iter", ctypes.c_int),
        ("nodes", ctypes.c_int),
        ("solve_time", ctypes.c_double),
        ("setup_time", ctypes.c_double),
    ]


class _Call(ctypes.Structure):
    _fields_ = [
        *((name, ctypes.c_void_p) for name in ("update", "solve", "work", "problem", "result")),
        *((name, ctypes.c_void_p) for name in ("lb", "ub", "C", "l", "u", "A", "b")),
        *((name, ctypes.c_void_p) for name in ("lower", "upper", "rows", "exitflag")),
        ("n", ctypes.c_long),
        ("r", ctypes.c_long),
        ("e", ctypes.c_long),
        ("mask", ctypes.c_int),
        ("deactivate", ctypes.c_void_p),
        ("pivot_tol", ctypes.c_void_p),
    ]


class _Library:
    """DAQP's functions and the compiled driver, loaded once."""

    def __init__(self) -> None:
        import daqp

        built = shared_daqp()  # the build an export compiles too (see qpik.solvers.daqp_build)
        daqp_library = ctypes.CDLL(str(built) if built is not None else daqp.__file__)
        source = C_TYPES + native_source("qpik.solvers", "daqp_driver.c")
        source += c_interface("qpik_daqp_solve", [("call", 1, 1)], [("flag", 1, 1)])
        driver = shared_library("qpik_daqp_run", source)
        if driver is None:
            raise OSError("no C compiler for the DAQP driver")
        self.run = ctypes.PyDLL(str(driver)).qpik_daqp_run  # a µs call: keeps the GIL
        self.run.argtypes = [ctypes.c_void_p, ctypes.c_int]
        self.run.restype = ctypes.c_int
        try:
            self.solve_function = ca.external("qpik_daqp_solve", str(driver))
        except RuntimeError as exc:
            raise OSError(f"loading the DAQP driver: {exc}") from exc
        self.setup = daqp_library.setup_daqp_main
        self.setup.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
        self.setup.restype = ctypes.c_int
        self.settings = daqp_library.allocate_daqp_settings
        self.settings.argtypes, self.settings.restype = [ctypes.c_void_p], None
        self.free = [daqp_library.free_daqp_workspace, daqp_library.free_daqp_ldp]
        for function in self.free:
            function.argtypes, function.restype = [ctypes.c_void_p], None
        self.update = ctypes.cast(daqp_library.daqp_update_ldp, ctypes.c_void_p).value
        self.solve = ctypes.cast(daqp_library.daqp_solve, ctypes.c_void_p).value
        self.deactivate = ctypes.cast(daqp_library.daqp_deactivate_constraints, ctypes.c_void_p).value


_LIBRARY: _Library | None = None
_CHECKED: bool | None = None


def _library() -> _Library:
    global _LIBRARY
    if _LIBRARY is None:
        _LIBRARY = _Library()
    return _LIBRARY


class NativeDaqp:
    r"""One DAQP workspace for QPs of ``qp``'s sizes (see :class:`~qpik.solvers.base.QP`):
    simple bounds lb ≤ x ≤ ub, then the rows l ≤ Cx ≤ u, then the equalities Ax = b
    (sense ``EQUALITY``). :meth:`aim` points it at a QP's arrays (which must stay alive
    and in place), :meth:`run` solves into ``x``."""

    def __init__(self, qp: QP) -> None:
        library = _library()
        n, r, e = qp.sizes
        m = n + r + e
        self.x, self._lam = np.zeros(n), np.zeros(m)
        self._lower, self._upper = np.zeros(m), np.zeros(m)
        self._rows = np.zeros((r + e, n)) if r and e else None
        self._sense = np.zeros(m, dtype=np.int32)
        self._sense[n + r :] = EQUALITY
        self._problem = _Problem(n=n, m=m, ms=n, nh=0, problem_type=0)
        self._problem.bupper, self._problem.blower = self._upper.ctypes.data, self._lower.ctypes.data
        self._problem.sense = self._sense.ctypes.data
        self._result = _Result(x=self.x.ctypes.data, lam=self._lam.ctypes.data)
        self._work = ctypes.create_string_buffer(_WORKSPACE_BYTES)  # zeroed, as DAQP expects
        library.settings(self._work)
        self._settings = _settings_of(self._work)  # before setup writes the rest of the workspace
        self._free = library.free
        self._call = _Call(
            update=library.update,
            solve=library.solve,
            work=ctypes.addressof(self._work),
            problem=ctypes.addressof(self._problem),
            result=ctypes.addressof(self._result),
            lower=self._lower.ctypes.data,
            upper=self._upper.ctypes.data,
            rows=None if self._rows is None else self._rows.ctypes.data,
            exitflag=ctypes.addressof(self._result) + _Result.exitflag.offset,
            n=n,
            r=r,
            e=e,
            mask=_UPDATE_ALL,
            deactivate=library.deactivate,
            pivot_tol=None
            if self._settings is None
            else ctypes.addressof(self._settings) + _Settings.pivot_tol.offset,
        )
        self._address = ctypes.addressof(self._call)
        self._run = library.run
        if self._address >= 1 << 53:  # (a double holds it exactly below)
            raise OSError("the DAQP driver's arguments lie beyond 2^53")
        solve = library.solve_function
        self._solve = CompiledFunction(solve, inputs=[np.array([float(self._address)])], native=lambda: solve)
        # update from the aimed QP's current values and solve into `x`; then `flag` holds
        # DAQP's exit flag (its update's when that failed)
        self.run: Callable[[], None] = self._solve.trigger
        self.flag = self._solve.outputs["flag"].reshape(-1)
        self.qp: QP | None = None
        self._arrays: tuple[np.ndarray, ...] = ()
        self.aim(qp)
        self.setup_flag = self._set_up(library.setup, n, r, e)

    def _set_up(self, setup: Callable[..., int], n: int, r: int, e: int) -> int:
        """DAQP set up on a stand-in problem of these sizes (H = I, unit rows, bounds ±1 and
        equalities at 0), which every solve replaces in full (an update of everything), so
        that a workspace starts alike whatever the data at its set-up, and as an exported
        library's (``qpik/standalone/native/runtime.c``, the same stand-in); DAQP's flag."""
        identity, zeros = np.eye(n), np.zeros(n)
        rows = np.zeros((max(r + e, 1), n))
        rows[np.arange(r + e), np.arange(r + e) % n] = 1.0
        self._lower[: n + r], self._upper[: n + r] = -1.0, 1.0
        self._lower[n + r :] = self._upper[n + r :] = 0.0
        problem = self._problem
        aimed = problem.H, problem.f, problem.A
        problem.H, problem.f = identity.ctypes.data, zeros.ctypes.data
        problem.A = rows.ctypes.data if r + e else None
        flag = setup(ctypes.byref(problem), self._work, ctypes.byref(ctypes.c_double()), 0)
        problem.H, problem.f, problem.A = aimed
        return int(flag)

    def aim(self, qp: QP) -> None:
        """Read this QP's arrays from now on (a QP of the same sizes)."""
        if qp is self.qp:
            return
        arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (qp.H, qp.g, qp.lb, qp.ub)]
        arrays += [np.ascontiguousarray(a, dtype=np.float64) for a in (qp.C, qp.l, qp.u, qp.A, qp.b)]
        H, g, lb, ub, C, l, u, A, b = arrays
        call, problem = self._call, self._problem
        call.lb, call.ub, call.C, call.l = lb.ctypes.data, ub.ctypes.data, C.ctypes.data, l.ctypes.data
        call.u, call.A, call.b = u.ctypes.data, A.ctypes.data, b.ctypes.data
        problem.H, problem.f = H.ctypes.data, g.ctypes.data
        _, r, e = qp.sizes
        rows = self._rows if self._rows is not None else (C if r else A)
        problem.A = rows.ctypes.data if r + e else None
        self.qp, self._arrays = qp, tuple(arrays)  # kept alive while DAQP reads them

    def limit(self, iterations: int, seconds: float) -> bool:
        """Stop later solves after ``iterations`` (DAQP's exit flag -4) or ``seconds`` of
        DAQP's own solve (checked every 32 iterations, exit flag -7; 0 for none); whether
        this DAQP's settings could be reached. The working set reached carries over."""
        if self._settings is None:
            return False
        self._settings.iter_limit, self._settings.time_limit = iterations, seconds
        return True

    def use_rows(self, count: int) -> bool:
        """Later solves read the first ``count`` rows of C alone (at most the rows it was
        set up with, and only without equality rows, which would follow them); whether it
        could. DAQP's working set keeps its indices."""
        n, r, e = self._call.n, self._lower.size - self._call.n, self._call.e
        if e or not 0 <= count <= r:
            return False
        self._problem.m, self._call.r = n + count, count
        return True

    @property
    def iterations(self) -> int:
        """The last solve's iterations."""
        return int(self._result.iter)

    @property
    def solve_time(self) -> float:
        """The last solve's time (s), as DAQP measures it."""
        return float(self._result.solve_time)

    def __del__(self) -> None:
        free = getattr(self, "_free", None)
        if free is not None:
            free[0](self._work)
            free[1](self._work)


def available() -> bool:
    """Whether :class:`NativeDaqp` works in this process (checked once, see the module)."""
    global _CHECKED
    if _CHECKED is None:
        try:
            _CHECKED = _self_test()
        except (OSError, AttributeError, ImportError):
            _CHECKED = False
    return _CHECKED


def _self_test() -> bool:
    # min ½|x|² + f·x  s.t.  -1 <= x <= 1,  x0 + x1 <= -0.5
    f = np.array([-1.0, 2.0])  # a bound and the row bind: x = (0.5, -1)
    qp = QP(
        np.eye(2),
        f,
        -np.ones(2),
        np.ones(2),
        np.ones((1, 2)),
        np.full(1, -np.inf),
        np.full(1, -0.5),
        np.zeros((0, 2)),
        np.zeros(0),
    )
    model = NativeDaqp(qp)
    if model.setup_flag < 0:
        return False
    model.run()
    first = model.flag[0] == 1 and model.iterations >= 1 and np.allclose(model.x, [0.5, -1.0], atol=1e-12)
    f[:] = [-1.0, -1.0]  # now the row alone binds: x = (-0.25, -0.25)
    model.run()
    return bool(first and model.flag[0] == 1 and np.allclose(model.x, [-0.25, -0.25], atol=1e-12))
