r"""The whole control step as one native call.

A step from Python calls the compiled problem, its staged rows, the active-row packer,
DAQP once per priority level and the projection onto the bounds one by one, with Python
in between (the frozen rows of a lower level, the checks of each answer). Here a single
C function (``native/step.c``, compiled once and cached beside DAQP's driver,
``solvers/native/daqp_driver.c``) does all of it on the same buffers: the pieces are
reached through the addresses of their compiled code (:func:`qpik.compiled.library_of`)
and their own argument and work arrays, DAQP through the workspaces the controller's
backends set up (:class:`qpik.solvers.daqp_native.NativeDaqp`). It computes what the
Python step computes, in the same order, so both agree to rounding.

What it does not handle it reports by a status (:data:`DONE` or one of the others) and
leaves untouched, and the Python step does it instead: an empty box (relaxing or raising
:class:`~qpik.InfeasibleError`), a NaN or inf input (the named
:class:`~qpik.InvalidInputError`), more active rows than the QPs hold, a change of rank
of a level's frozen rows, a solve other than optimal (softening, relaxing, the errors),
and an answer outside its bounds. Rows with a pair in contact that read another command
than the answer are evaluated again at it and the levels solved again, as the Python
step does. The Python step leaves the workspaces (sizes, rows) as the next native step
reads them, so :class:`NativeStep` is aimed again after it (:meth:`NativeStep.aim`).

Each level's minimiser under its equalities alone is computed first (at the top level,
which has none, the unconstrained minimiser; below it, under the frozen rows: a Cholesky
factor and the range space of the rows); when it satisfies every bound and row it is the
level's answer, and DAQP, which would reach it only after adding the equalities to its
working set one by one and finding nothing else binds, is not called (its working set
then carries over to the next solve that needs it). When the frozen rows leave one
direction free (a 7-joint arm under a 6-row frame task), the level's QP is a
one-dimensional one on the segment of that line the bounds and rows admit, and its
minimiser is taken in closed form (``qpik_line_minimiser``), whatever binds. The Python
step takes the same C first (:meth:`NativeStep.minimiser`), so that both agree bit for
bit.

From Python the step is called as a function of a CPython extension
(``native/python_step.c``, the step compiled with it into one library, :func:`_python_call`),
which also does the input checks that need no Python (q a float64 array of n values, dt
the last one, no other step under way) and returns the answer's new array: a ctypes call or
a CasADi buffer's trigger, and the Python around them, cost more, most of all when other
work between the steps has left them out of the caches. Without Python's headers the step
is called through a CasADi buffer (:meth:`NativeStep.run`).

Environment: ``QPIK_NATIVE_STEP=0`` keeps every step in Python (as without a compiler).
"""

from __future__ import annotations

import ctypes
import functools
import os
from collections.abc import Callable, Sequence
from typing import Any

import casadi as ca
import numpy as np

from qpik.compiled import (
    C_TYPES,
    CompiledFunction,
    c_interface,
    external,
    library_of,
    native_source,
    python_extension,
    shared_library,
)
from qpik.problem import Level, Problem
from qpik.solvers import daqp_native
from qpik.solvers.base import QP, QPSolver

BOUND_TOL2 = 1e-12  # squared largest backend overshoot of a bound (1e-6) that is projected back
SAME_COMMAND = 1e-4  # rad (or m) per step: commands closer than this leave rows in contact as they are
DONE = 0
RANK = 4  # a lower level's frozen rows changed rank: ``report[3]`` says which, the levels above stand
STATUS = {
    1: "a non-finite input",
    2: "an empty box",
    3: "more active rows than the QPs hold",
    4: "a change of rank of the frozen rows",
    5: "a solve other than optimal",
    6: "an answer outside its bounds",
}
_pointer = ctypes.c_void_p


class _Piece(ctypes.Structure):
    _fields_ = [(name, _pointer) for name in ("function", "arg", "res", "iw", "w")]


class _Level(ctypes.Structure):
    _fields_ = [
        *((name, _pointer) for name in ("daqp", "H", "g", "C", "l", "u")),
        *((name, _pointer) for name in ("Z", "independent", "mask", "held", "compiled_g")),
        *((name, _pointer) for name in ("A", "b", "held_g", "kept")),
        ("r", ctypes.c_long),
        ("m", ctypes.c_long),
        ("rows", ctypes.c_long),
        ("held_mask", ctypes.c_double),
        ("slots", _pointer),
    ]


class _Step(ctypes.Structure):
    _fields_ = [
        *((name, _pointer) for name in ("pieces", "levels", "lb", "ub", "gap", "input_sum")),
        *(
            (name, _pointer)
            for name in ("count", "capacity", "contacts", "dt", "qd_prev", "qd", "x", "report")
        ),
        *((name, _pointer) for name in ("work", "l", "u", "before_l", "before_u", "last")),
        *((name, ctypes.c_long) for name in ("n", "pieces_count", "levels_count", "contacts_count")),
        ("rows", ctypes.c_long),
        ("stages", ctypes.c_long),
        ("bound_tol2", ctypes.c_double),
        ("same_command", ctypes.c_double),
        ("keep_above", ctypes.c_int),
        ("flag", ctypes.c_int),
        ("grow", _pointer),
        ("grow_context", _pointer),
    ]


def source() -> str:
    """The step's C (DAQP's driver, then ``native/step.c``), without CasADi's interface."""
    driver = native_source("qpik.solvers", "daqp_driver.c")
    return C_TYPES + driver + native_source("qpik", "step.c")


@functools.cache
def _driver() -> tuple[ca.Function, ctypes.CDLL] | None:
    """The step compiled as a function of CasADi's C interface (the address of a step's
    struct in, its status out) and its library (for the level kernels), or None without
    a compiler."""
    code = source() + c_interface("qpik_native_step", [("step", 1, 1)], [("status", 1, 1)])
    library = shared_library("qpik_native_step", code)
    if library is None:
        return None
    try:
        function = external("qpik_native_step", library, code)
    except RuntimeError:
        return None
    loaded = ctypes.PyDLL(str(library))  # µs calls: they keep the GIL
    loaded.qpik_level_freeze.argtypes = loaded.qpik_level_minimiser.argtypes = [_pointer, ctypes.c_long]
    loaded.qpik_level_freeze.restype, loaded.qpik_level_minimiser.restype = ctypes.c_long, ctypes.c_int
    return function, loaded


class _PythonBlock(ctypes.Structure):
    """What ``native/python_step.c`` reads besides its arguments (its qpik_python_block)."""

    _fields_ = [("step", _pointer), ("q", _pointer), ("outcome", _pointer)]


PythonCall = Callable[[int, list[bool], Any, Any], "np.ndarray | int | None"]  # see native/python_step.c


@functools.cache
def _python_call() -> PythonCall | None:
    """The step as a function of a CPython extension (``native/python_step.c``, compiled with
    the step into one library, :func:`qpik.compiled.python_extension`), or None: no
    compiler, no headers, or a Python without the GIL (the call relies on holding it)."""
    module = python_extension("qpik_python_step", source() + native_source("qpik", "python_step.c"))
    return None if module is None else module.step  # type: ignore[no-any-return]


@functools.cache
def _address(library: str, symbol: str) -> int:
    """The address of ``symbol`` in ``library`` (loaded once, kept loaded)."""
    value = ctypes.cast(getattr(ctypes.CDLL(library), symbol), _pointer).value
    assert value is not None
    return value


class PieceCall:
    """A compiled function (``compiled``) with its argument and result arrays (the
    addresses of its buffers) and work arrays, for a direct C call."""

    def __init__(self, piece: CompiledFunction) -> None:
        compiled = piece.compiled
        found = library_of(compiled)
        assert compiled is not None and found is not None
        self.compiled: ca.Function = compiled
        self.arg = np.zeros(max(compiled.sz_arg(), 1), dtype=np.uintp)
        self.res = np.zeros(max(compiled.sz_res(), 1), dtype=np.uintp)
        self.arg[: len(piece.inputs)] = [a.ctypes.data for a in piece.inputs]
        self.res[: len(piece.outputs)] = [a.ctypes.data for a in piece.outputs.values()]
        self.iw = np.zeros(max(compiled.sz_iw(), 1), dtype=np.int64)
        self.w = np.zeros(max(compiled.sz_w(), 1))
        self.struct = _Piece(
            _address(*found),
            self.arg.ctypes.data,
            self.res.ctypes.data,
            self.iw.ctypes.data,
            self.w.ctypes.data,
        )


def _native_model(solver: QPSolver | None) -> daqp_native.NativeDaqp | None:
    """The DAQP workspace a level's backend (a ``DaqpSolver``, whose module imports DAQP
    itself: not imported here) drives natively, or None."""
    model = getattr(solver, "_model", None)  # the workspace it set up for the level's QP
    return model if isinstance(model, daqp_native.NativeDaqp) else None


class NativeStep:
    """The native step of a :class:`~qpik.problem.Problem` (see the module).

    :meth:`run` (when :attr:`whole`: every piece compiled, no numpy rows) returns
    :data:`DONE`, the command then in ``qd`` and ``problem.qd_prev`` and ``report``
    holding the iterations, DAQP's solve time in s and the first level left no freedom
    (0: none), or another status (:data:`STATUS`), after which nothing of the step's
    outcome was written; after :data:`RANK` with ``report[3] = k > 0`` the levels above
    ``k`` were solved (their answer in ``qd``, their figures in ``report``), and a Python
    step may go on from level ``k``. :meth:`freeze` and :meth:`minimiser` are a lower level's
    arithmetic for the Python step, the same C as the native step's."""

    def __init__(self, problem: Problem, driver: ca.Function, library: ctypes.CDLL) -> None:
        self._problem = problem
        n = problem.robot.n
        pieces = problem.pieces if problem.pieces is not None and _all_compiled(problem.pieces) else None
        self.whole = pieces is not None and os.environ.get("QPIK_NATIVE_STEP", "1") != "0"
        self._pieces = [PieceCall(piece) for piece in pieces or ()]
        self._piece_structs = (_Piece * max(len(self._pieces), 1))(*(p.struct for p in self._pieces))
        self._levels = (_Level * len(problem.levels))()
        self._models: list[daqp_native.NativeDaqp | None] = [None] * len(problem.levels)  # kept alive
        self._qps: list[QP | None] = [None] * len(problem.levels)  # each level's QP, as aimed at
        self.qd, self._x = np.zeros(n), np.zeros(n)
        self.report = np.zeros(4)
        self._work = np.zeros(3 * n * n + 2 * n)
        self._contacts = np.array([c.ctypes.data for c in problem.contacts], dtype=np.uintp)
        out = problem.function.outputs
        l, u = (out[key][:, 0] if problem.rows else np.zeros(0) for key in ("l", "u"))
        self._scratch = np.zeros(2 * l.size + n)  # the rows' bounds before a restage, the last command
        self._struct = self._step_struct(problem, l, u)
        address = ctypes.addressof(self._struct)
        if address >= 1 << 53:  # (a double holds it exactly below)
            raise OSError("the step's struct lies beyond 2^53")
        self._call = CompiledFunction(driver, inputs=[np.array([float(address)])], native=lambda: driver)
        self._run = self._call.trigger
        self._status = self._call.outputs["status"].reshape(-1)
        self._freeze, self._minimiser = library.qpik_level_freeze, library.qpik_level_minimiser
        self._address = address
        # 1 after a step that ran natively to the end, else 0; the last run's status (a
        # python_call that read nothing writes neither)
        self.outcome = np.zeros(2)
        self.python_call = _python_call() if self.whole else None
        self._block = _PythonBlock(address, problem.q.ctypes.data, self.outcome.ctypes.data)
        self.python_block = ctypes.addressof(self._block)
        for k in range(len(problem.levels)):
            self.aim_level(k)

    def _step_struct(self, problem: Problem, l: np.ndarray, u: np.ndarray) -> _Step:
        """What the C step reads: the addresses of the problem's buffers and of this
        object's, the sizes, and the tolerances (``native/step.c``'s qpik_step)."""
        n, active = problem.robot.n, problem.active
        packed = None if active is None else active.packed
        return _Step(
            pieces=ctypes.addressof(self._piece_structs),
            levels=ctypes.addressof(self._levels),
            lb=problem.lb.ctypes.data,
            ub=problem.ub.ctypes.data,
            gap=problem.gap.ctypes.data,
            input_sum=problem.input_sum.ctypes.data,
            count=None if active is None else active.count.ctypes.data,
            capacity=None if packed is None else packed.inputs[3].ctypes.data,
            contacts=self._contacts.ctypes.data,
            dt=problem.dt.ctypes.data,
            qd_prev=problem.qd_prev.ctypes.data,
            qd=self.qd.ctypes.data,
            x=self._x.ctypes.data,
            report=self.report.ctypes.data,
            work=self._work.ctypes.data,
            l=l.ctypes.data,
            u=u.ctypes.data,
            before_l=self._scratch.ctypes.data,
            before_u=self._scratch[l.size :].ctypes.data,
            last=self._scratch[2 * l.size :].ctypes.data,
            rows=l.size,
            stages=len(problem.stages),
            n=n,
            pieces_count=len(self._pieces),
            levels_count=len(problem.levels),
            contacts_count=len(problem.contacts),
            bound_tol2=BOUND_TOL2,
            same_command=SAME_COMMAND,
        )

    @classmethod
    def of(cls, problem: Problem) -> NativeStep | None:
        """The native step of ``problem``, or None without a compiler."""
        driver = _driver()
        return None if driver is None else cls(problem, *driver)

    def may_run(self, top: QPSolver | None) -> bool:
        """Whether steps may run natively with ``top`` the top level's backend (see
        :func:`drives_daqp`): else :meth:`aim` need never be called."""
        return self.whole and drives_daqp(top)

    def aim(self) -> bool:
        """Read the levels' QPs and DAQP workspaces as they are now (after a Python step);
        whether :meth:`run` may be called (a level without a workspace yet, when its
        minimiser under its equalities does not answer it, leaves its step to Python)."""
        if not self.whole:
            return False
        for k in range(len(self._problem.levels)):
            self.aim_level(k)
        return True

    def aim_level(self, k: int) -> None:
        """Read level ``k``'s QP and DAQP workspace as they are now."""
        level = self._problem.levels[k]
        model = _native_model(level.solver)
        if model is not None and model.qp is not level.qp:
            model = None
        self._models[k], self._qps[k] = model, level.qp
        self._levels[k] = _level(level, model)

    @property
    def layout(self) -> tuple[Any, list[PieceCall], list[Any], np.ndarray]:
        """What the C step reads: its struct, the pieces' calls, the levels' structs and
        the addresses of the contact counts (for an export, :mod:`qpik.standalone`)."""
        return self._struct, self._pieces, list(self._levels), self._contacts

    def run(self) -> int:
        """One step (see the class); its status."""
        self._run()
        status = int(self._status[0])
        self.outcome[0], self.outcome[1] = status == DONE, status
        return status

    def freeze(self, k: int, qd: np.ndarray) -> int:
        """Write level ``k``'s frozen rows at the answer ``qd`` of the levels above (its QP
        sized for them); the directions they leave free."""
        if self._qps[k] is not self._problem.levels[k].qp:  # resized since
            self.aim_level(k)
        self.qd[...] = qd
        return int(self._freeze(self._address, k))

    def minimiser(self, k: int) -> np.ndarray | None:
        """Level ``k``'s minimiser under its equalities alone (the frozen rows; none at the
        top level), when it satisfies every bound and row (then it is the level's answer),
        else None; for ``k > 0`` after :meth:`freeze`."""
        if self._qps[k] is not self._problem.levels[k].qp:  # resized since
            self.aim_level(k)
        return self._x.copy() if self._minimiser(self._address, k) else None


def drives_daqp(solver: QPSolver | None) -> bool:
    """Whether ``solver`` is a DAQP backend that drives DAQP natively, as the native step
    does (the Python step then takes the top level's minimiser from the same C first)."""
    return getattr(solver, "name", None) == "daqp" and getattr(solver, "native", False) is True


def _all_compiled(pieces: Sequence[CompiledFunction]) -> bool:
    return all(library_of(piece.compiled) is not None for piece in pieces)


def _level(level: Level, model: daqp_native.NativeDaqp | None) -> _Level:
    """The C view of one level (see ``native/step.c``)."""
    qp = level.qp
    struct = _Level(
        daqp=None if model is None else model._address,  # DAQP's call, as its driver takes it
        H=qp.H.ctypes.data,
        g=qp.g.ctypes.data,
        C=qp.C.ctypes.data,
        l=qp.l.ctypes.data,
        u=qp.u.ctypes.data,
        r=qp.l.size,
    )
    if level.frozen is None:
        return struct
    assert level.independent is not None and level.independent_mask is not None
    assert level.held is not None and level.compiled_g is not None and level.held_g is not None
    struct.Z, struct.independent = level.frozen.ctypes.data, level.independent.ctypes.data
    struct.mask, struct.held = level.independent_mask.ctypes.data, level.held.ctypes.data
    struct.compiled_g, struct.held_g = level.compiled_g.ctypes.data, level.held_g.ctypes.data
    struct.A, struct.b = qp.A.ctypes.data, qp.b.ctypes.data
    struct.kept = level.held_rows.ctypes.data
    struct.m, struct.rows = level.frozen.shape[0], qp.A.shape[0]
    struct.held_mask = level.held_mask
    return struct
