"""``qpik.export``: a controller written out as a self-contained C99 library.

The library runs the controller's native step (:mod:`qpik.native_step`) without Python:
the same compiled pieces (their C, written again), the same step (``native/step.c``),
DAQP from qpik's copy of its sources (``qpik/solvers/daqp``, DAQP 0.11.0 unchanged with
its MIT licence), compiled as qpik compiles it for the native step
(:mod:`qpik.solvers.daqp_build`), so that both give the same answers, and a library that
builds with no network and no DAQP installed. Its workspace is one
struct the caller owns; :mod:`qpik.standalone.memory` lays every buffer of the step in
it, and its initial data is that of a new controller of the same parts (:func:`_fresh`:
the parameters as they are, no last command), whatever the exported one has stepped
through.

What the step leaves to Python here is a status there: a NaN or inf input, or a step
while a task has no target written through the library yet (``keep_targets``), is
``<NAME>_INVALID_INPUT`` (:class:`~qpik.InvalidInputError`), and so is a value written to
a parameter that Python refuses where it is written (:mod:`qpik.standalone.checks`: the
setter then writes nothing); an empty box or an
infeasible top level ``<NAME>_INFEASIBLE`` (:class:`~qpik.InfeasibleError`, as with
``on_infeasible="raise"``; the softening of rows in contact is not exported), any other
failure ``<NAME>_SOLVER_ERROR`` (:class:`~qpik.SolverError`). A change of rank of a
lower level's frozen rows switches to a DAQP workspace set up for that many rows (one
per count, at init), and more active rows than the QPs hold to the next capacity (the
Python package's packer grows by powers of two; each capacity has its workspaces set up
at init).
"""

from __future__ import annotations

import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from qpik._checks import RIGID_TOL
from qpik.collision.obstacle import Obstacle
from qpik.compiled import C_TYPES, library_of, native_source, source_of
from qpik.controller import Controller
from qpik.exceptions import ExportError
from qpik.native_step import BOUND_TOL2, SAME_COMMAND, PieceCall, source
from qpik.parameters import Parametrized
from qpik.solvers import daqp_build
from qpik.standalone import checks
from qpik.standalone.memory import Memory

STATUS = {"OK": 0, "INVALID_INPUT": 1, "INFEASIBLE": 2, "SOLVER_ERROR": 3, "UNKNOWN_PARAMETER": 4}
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


@dataclass
class Parameter:
    """One parameter of the exported library: its owner's name, its own, where it lies in
    the workspace's data, how many numbers it holds, the rule a value written to it must
    meet (:func:`qpik.standalone.checks.kind`), and whether it is a target that a step
    needs written first (``unset``: not given by the export)."""

    owner: str
    name: str
    offset: int
    size: int
    kind: int = checks.FINITE
    target: bool = False  # a task's target (checks.target_of)
    unset: bool = False  # a target NAME_step waits for: written through the library alone
    note: str = ""  # what the header says besides its size and rule


def owner_names(controller: Controller) -> dict[int, str]:
    """The name of every task, constraint and part in an export, by ``id``: its ``name``
    when it has one, else its class name in snake case and its index in the controller's
    list (``frame_task_0``, ``joint_velocity_limits_1``); a part's, its owner's and its
    own (``collision_avoidance_2_box``)."""
    names: dict[int, str] = {}
    for items in (controller.tasks, controller.constraints):
        for index, item in enumerate(items):
            name = _given_name(item) or f"{_snake(type(item).__name__)}_{index}"
            names[id(item)] = name
            for part_index, part in enumerate(item.parts()):
                own = _given_name(part) or f"{_snake(type(part).__name__)}_{part_index}"
                names[id(part)] = f"{name}_{own}"
    return names


def _given_name(owner: Parametrized) -> str | None:
    name = getattr(owner, "name", None)
    return name if isinstance(name, str) and name else None


def _snake(name: str) -> str:
    return re.sub(r"(?<=[a-z0-9])([A-Z])", r"_\1", name).lower()


def export(
    controller: Controller, directory: str | Path, name: str | None = None, keep_targets: bool = False
) -> Path:
    """Write ``controller`` as a C99 library into ``directory``: ``NAME.h`` (the API),
    ``NAME.c`` (the workspace, its set-up, the parameters and the step), ``NAME_plan.h``
    (where its buffers lie, its initial data), one C file per compiled piece, ``daqp/``
    (DAQP's sources and licence), ``CMakeLists.txt`` and ``README.md``.

    Args:
        controller: a controller whose step runs natively (``controller.native``), with
            DAQP and ``on_infeasible="raise"``.
        directory: where to write (made if missing).
        name: the library's name, a C identifier (default ``qpik_<robot>``); its
            functions are ``NAME_init``, ``NAME_step``, ...
        keep_targets: whether the targets the tasks have now count as written at
            ``NAME_init``. By default (False) ``NAME_step`` returns ``INVALID_INPUT`` until
            every task that needs a target (a pose task, a drift correction's reference) has
            had one written through the library, whatever it had in Python: the library
            starts in another program, at a time and pose the export did not see, where a
            target left from the exporting session would drive the arm somewhere nobody
            asked for. True: those of the tasks that are ready in Python at the export
            start written (with the values they have now), as a new ``Controller`` of the
            same tasks would.

    Returns:
        pathlib.Path: the directory.

    Raises:
        ExportError: the controller has a part that cannot run without Python (numpy or
            python-fcl rows, a backend other than DAQP, ``on_infeasible="relax"``, no C
            compiler), ``name`` is not a C identifier, a task says when it is ready but
            not through a target the export knows, or a parameter has a check of its own
            (:mod:`qpik.standalone.checks`).
    """
    name = name or "qpik_" + re.sub(r"\W", "_", controller.robot.name)
    if not _IDENTIFIER.match(name):
        raise ExportError(f"name must be a C identifier, got {name!r}")
    _check(controller)
    target = Path(directory)
    target.mkdir(parents=True, exist_ok=True)
    plan = _Plan(_fresh(controller), name, keep_targets)
    for piece, text in plan.piece_sources.items():
        (target / piece).write_text(text)
    (target / f"{name}_plan.h").write_text(plan.header())
    (target / f"{name}.h").write_text(plan.api())
    (target / f"{name}.c").write_text(plan.library())
    (target / "CMakeLists.txt").write_text(plan.cmake())
    (target / "README.md").write_text(plan.readme())
    daqp = target / "daqp"
    if daqp.exists():
        shutil.rmtree(daqp)
    shutil.copytree(daqp_build.folder(), daqp)
    (daqp / "daqp.c").write_text(daqp_build.unity_source(""))
    return target


def _check(controller: Controller) -> None:
    problem = controller.problem
    if controller.solver != "daqp":
        raise ExportError(f"only the DAQP backend exports, not {controller.solver!r}")
    if controller.on_infeasible != "raise":
        raise ExportError("on_infeasible='relax' does not export: the library reports an infeasible step")
    if problem.hooks.updating or problem.numeric:
        owners = problem.hooks.constraints or problem.row_owners
        raise ExportError(f"rows computed by Python (numpy or python-fcl) do not export: {owners}")
    if not controller.native:
        raise ExportError("the step does not run natively here (no C compiler, or QPIK_NATIVE_STEP=0)")


def _fresh(controller: Controller) -> Controller:
    """A controller of the same parts (robot, tasks, constraints, settings) that has not
    stepped: what ``NAME_init`` starts from, as a new controller would (no last command,
    the row packer's first capacity, every DAQP workspace fresh), whatever the exported
    one has stepped through. Its parameters are the parts' own (targets, weights, poses),
    as they are now; whether its targets count as written is ``export``'s ``keep_targets``."""
    return Controller(
        controller.robot,
        controller.tasks,
        controller.constraints,
        controller.solver,
        controller.on_infeasible,
        controller.regularization,
    )


class _Plan:
    """Everything an export writes, read from the controller's native step."""

    def __init__(self, controller: Controller, name: str, keep_targets: bool = False) -> None:
        native = controller._native  # the step the library runs, as laid out in memory
        assert native is not None
        self.name, self.controller, problem = name, controller, controller.problem
        self.n = n = controller.robot.n
        step, pieces, levels, contacts = native.layout
        self.pieces = pieces
        memory = self.memory = Memory()
        for piece in pieces:
            _add_piece(memory, piece)
        sizes = {
            "lb": n, "ub": n, "gap": 1, "input_sum": 1, "count": 1, "capacity": 1, "dt": 1,
            "qd_prev": n, "qd": n, "x": n, "report": 4, "work": 3 * n * n + 2 * n,
            "l": step.rows, "u": step.rows, "before_l": step.rows, "before_u": step.rows, "last": n,
        }  # fmt: skip
        for field, count in sizes.items():
            memory.add(getattr(step, field), count)
        for address in contacts:
            memory.add(int(address), 1)
        active = problem.active
        packed = None if active is None else active.packed
        self.rmax = problem.rows if packed is None else packed.outputs["lp"].size
        # the packed rows' capacities, as qpik.active_rows grows them (each QP size gets its
        # DAQP workspaces at init), and the one in use now
        self.capacities, self.group = [self.rmax], 0
        if packed is not None:
            first = min(8, self.rmax)
            self.capacities = [
                first,
                *(1 << b for b in range(4, self.rmax.bit_length()) if first < 1 << b < self.rmax),
            ]
            self.capacities += [self.rmax] if self.capacities[-1] < self.rmax else []
            self.group = self.capacities.index(int(packed.inputs[3][0]))
        for level in levels:
            _add_level(memory, level, n)
        self.steps_at = [memory.offset(getattr(step, field)) for field in sizes]
        self.contact_at = [memory.offset(int(a)) for a in contacts]
        self.step = step
        self.data = memory.data()
        self._owned = memory.size  # the export's own buffers follow the copied ones
        self.levels = [self._level(k, level) for k, level in enumerate(levels)]
        self.data = np.concatenate([self.data, np.zeros(self._owned - memory.size)])
        self.parameters = self._parameters(keep_targets)
        self.obstacles = self._obstacles()
        self.piece_sources = {f"{name}_piece{k}.c": _piece_source(piece) for k, piece in enumerate(pieces)}

    def _own(self, count: int) -> int:
        offset, self._owned = self._owned, self._owned + count
        return offset

    def _level(self, k: int, level: Any) -> dict[str, int]:
        memory, n = self.memory, self.n
        r = self.rmax
        plan = {
            "H": memory.offset(level.H),
            "C": memory.offset(level.C) if r else -1,
            "l": memory.offset(level.l) if r else -1,
            "u": memory.offset(level.u) if r else -1,
            "r": r,
            "m": level.m,
        }
        if k == 0:
            return plan | {"g": memory.offset(level.g), "Z": -1, "independent": -1, "mask": -1}
        held_g = self._own(n)
        plan |= {"g": held_g, "held_g": held_g, "A": self._own(n * n), "b": self._own(n)}
        for field in ("Z", "independent", "mask", "held", "compiled_g"):
            plan[field] = memory.offset(getattr(level, field))
        return plan

    def _parameters(self, keep_targets: bool) -> list[Parameter]:
        names = owner_names(self.controller)
        found, seen = [], set()
        for owner in self.controller.problem.owners:
            owner_name = names.get(id(owner), _snake(type(owner).__name__))
            for parameter, view in owner.parameters.items():
                if (owner_name, parameter) in seen:
                    raise ExportError(f"two parameters named {owner_name}.{parameter}: give the owners names")
                seen.add((owner_name, parameter))
                if not view.flags.c_contiguous:
                    raise ExportError(f"{owner_name}.{parameter} is not one contiguous block")
                offset = self.memory.offset(view.ctypes.data)
                note = _OBSTACLE_POSE if isinstance(owner, Obstacle) and parameter == "pose" else ""
                target = checks.target_of(owner) == parameter
                unset = target and not (keep_targets and getattr(owner, "ready", False))
                rule = checks.kind(owner, parameter)
                found.append(Parameter(owner_name, parameter, offset, view.size, rule, target, unset, note))
        return found

    def _obstacles(self) -> list[tuple[int, int]]:
        """Where each obstacle's pose and twist lie in the workspace's data."""
        return [
            (
                self.memory.offset(owner.parameters["pose"].ctypes.data),
                self.memory.offset(owner.parameters["twist"].ctypes.data),
            )
            for owner in self.controller.problem.owners
            if isinstance(owner, Obstacle)
        ]

    # -- the files ----------------------------------------------------------------------------

    def header(self) -> str:
        """``NAME_plan.h``: sizes, tables and the initial data (read by ``NAME.c`` alone)."""
        name, n = self.name, self.n
        plans, args, results, iw, w = self._piece_plans()
        levels, kept, slots = self._level_plans()
        defines = {
            "QPIK_NQ": n, "QPIK_DATA": max(self.data.size, 1), "QPIK_ARGS": len(args),
            "QPIK_RESULTS": len(results), "QPIK_IW": max(iw, 1), "QPIK_W": max(w, 1),
            "QPIK_PIECES": len(self.pieces), "QPIK_LEVELS": len(self.levels),
            "QPIK_CONTACTS": len(self.contact_at), "QPIK_KEPT": kept, "QPIK_SLOTS": slots,
            "QPIK_RMAX": self.rmax, "QPIK_ROWS": self.step.rows, "QPIK_STAGES": self.step.stages,
            "QPIK_GROUPS": len(self.capacities), "QPIK_GROUP": self.group,
            "QPIK_PARAMETERS": len(self.parameters), "QPIK_Q_AT": args[0],
            "QPIK_OBSTACLES": len(self.obstacles),
            "QPIK_BOUND_TOL2": repr(BOUND_TOL2), "QPIK_SAME_COMMAND": repr(SAME_COMMAND),
            "QPIK_RIGID_TOL2": repr(RIGID_TOL**2),
        }  # fmt: skip
        lines = [f"/* {name}: the plan of an exported qpik controller (generated; see README.md) */"]
        lines += [f"#define {key} {value}" for key, value in defines.items()]
        lines += [f"#define QPIK_{key}_STATUS {value}" for key, value in STATUS.items()]
        lines += [
            f"#define QPIK_API(x) {name}_##x",
            f"typedef int (*qpik_piece_fn){_SIGNATURE};",
            "typedef struct { qpik_piece_fn function; long arg, res, iw, w; } qpik_piece_plan;",
            "typedef struct { long " + ", ".join(_LEVEL_FIELDS) + ", kept, slot, slots; } qpik_level_plan;",
            "typedef struct { const char *owner, *name; long offset; int size, kind, unset; }"
            " qpik_parameter_plan;",
            "typedef struct { long pose, twist; } qpik_obstacle_plan;",
        ]
        lines += [f"int {library_of(p.compiled)[1]}{_SIGNATURE};" for p in self.pieces]  # type: ignore[index]
        lines.append(_table("qpik_piece_plan", "qpik_piece_plans", plans))
        lines.append(_table("long", "qpik_arg_at", map(str, args)))
        lines.append(_table("long", "qpik_res_at", map(str, results)))
        lines.append(_table("long", "qpik_step_at", map(str, self.steps_at)))
        lines.append(_table("long", "qpik_contact_at", map(str, self.contact_at or [-1])))
        lines.append(_table("long", "qpik_capacities", map(str, self.capacities)))
        lines.append(_table("qpik_level_plan", "qpik_level_plans", levels))
        parameters = [
            f'{{"{p.owner}", "{p.name}", {p.offset}, {p.size}, {p.kind}, {int(p.unset)}}}'
            for p in self.parameters
        ]
        lines.append(_table("qpik_parameter_plan", "qpik_parameters", parameters or ['{"", "", 0, 0, 0, 0}']))
        obstacles = [f"{{{pose}, {twist}}}" for pose, twist in self.obstacles]
        lines.append(_table("qpik_obstacle_plan", "qpik_obstacle_plans", obstacles or ["{-1, -1}"]))
        lines.append(_table("double", "qpik_initial", map(_c_double, self.data)))
        return "\n".join(lines) + "\n"

    def _piece_plans(self) -> tuple[list[str], list[int], list[int], int, int]:
        """Each compiled piece's plan (its function, where its arguments, results and work
        arrays start), the workspace offsets of every argument and result, and the
        integer and real work sizes in all."""
        args: list[int] = []
        results: list[int] = []
        iw = w = 0
        plans = []
        for piece in self.pieces:
            plans.append(f"{{{library_of(piece.compiled)[1]}, {len(args)}, {len(results)}, {iw}, {w}}}")  # type: ignore[index]
            args += [self.memory.offset(int(a)) for a in piece.arg]
            results += [self.memory.offset(int(a)) for a in piece.res]
            iw, w = iw + piece.iw.size, w + piece.w.size
        return plans, args, results, iw, w

    def _level_plans(self) -> tuple[list[str], int, int]:
        """Each level's plan (its fields, where its kept rows and DAQP slots start, how many
        slots: one for the top level, one per rank 0..n below it), and the kept rows and
        slots in all."""
        kept = 0
        levels, slots = [], 0
        for k, level in enumerate(self.levels):
            count = 1 if k == 0 else self.n + 1
            fields = ", ".join(str(level.get(f, -1)) for f in _LEVEL_FIELDS)
            levels.append(f"{{{fields}, {kept}, {slots}, {count}}}")
            kept += max(level["m"], 1)
            slots += count * len(self.capacities)
        return levels, kept, slots

    def api(self) -> str:
        """``NAME.h``: the pinned ABI."""
        name, upper = self.name, self.name.upper()
        setters = "\n".join(
            f"/* {p.owner}.parameters[{p.name!r}]: {p.size} values, {checks.RULES[p.kind]}{_target_note(p)}"
            f"{p.note} */\n"
            f"{upper}_API int {name}_set_{_setter(p)}({name}_workspace *ws, const double *value);"
            for p in self.parameters
        )
        statuses = "\n".join(f"#define {upper}_{key} {value}" for key, value in STATUS.items())
        return _API.format(name=name, upper=upper, n=self.n, statuses=statuses, setters=setters)

    def library(self) -> str:
        """``NAME.c``: the plan, DAQP's headers, qpik's step and the runtime, then the
        typed setters."""
        name, upper = self.name, self.name.upper()
        parts = [
            "#define CASADI_SYMBOL_EXPORT",  # qpik's own C entry points stay inside the library
            f'#include "{name}.h"',
            f"#define QPIK_EXPORTED {upper}_API",
            "#include <math.h>\n#include <stdint.h>\n#include <stdlib.h>",
            '#include "api.h"\n#include "utils.h"\n#include "auxiliary.h"',  # DAQP's
            C_TYPES,
            f'#include "{name}_plan.h"',
            source().replace(C_TYPES, ""),
            native_source("qpik.standalone", "checks.c"),
            native_source("qpik.standalone", "runtime.c"),
        ]
        parts += [
            f"{upper}_API int {name}_set_{_setter(p)}({name}_workspace *ws, const double *value) {{\n"
            f'  return {name}_set_parameter(ws, "{p.owner}", "{p.name}", value, {p.size});\n}}'
            for p in self.parameters
        ]
        return "\n".join(parts) + "\n"

    def cmake(self) -> str:
        pieces = " ".join(self.piece_sources)
        return _CMAKE.format(name=self.name, pieces=pieces, daqp_flags=";".join(daqp_build.FLAGS))

    def readme(self) -> str:
        rows = "\n".join(
            f"| `{p.owner}` | `{p.name}` | {p.size} | {checks.RULES[p.kind]} | {_first_step(p)} |"
            for p in self.parameters
        )
        return _README.format(
            name=self.name,
            daqp_flags=" ".join(daqp_build.FLAGS),
            upper=self.name.upper(),
            robot=self.controller.robot.name,
            n=self.n,
            parameters=rows,
        )


_OBSTACLE_POSE = (
    "; the library does not estimate the obstacle's twist from\n   successive poses as "
    "Obstacle.set_pose does: write its twist after each new pose (zeros for a\n   jump); "
    "a step after a new pose without one returns INVALID_INPUT"
)
_LEVEL_FIELDS: tuple[str, ...] = ("H", "g", "C", "l", "u", "r", "Z", "independent", "mask", "held")
_LEVEL_FIELDS += ("compiled_g", "A", "b", "held_g", "m")
_SIGNATURE = "(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem)"


def _add_piece(memory: Memory, piece: PieceCall) -> None:
    compiled = piece.compiled
    for i in range(compiled.n_in()):
        memory.add(int(piece.arg[i]), compiled.numel_in(i))
    for i in range(compiled.n_out()):
        memory.add(int(piece.res[i]), compiled.numel_out(i))


def _add_level(memory: Memory, level: Any, n: int) -> None:
    memory.add(level.H, n * n)
    memory.add(level.g, n)
    memory.add(level.C, level.r * n)
    memory.add(level.l, level.r)
    memory.add(level.u, level.r)
    if level.Z:
        memory.add(level.Z, level.m * n)
        memory.add(level.independent, level.m)
        memory.add(level.mask, 1)
        memory.add(level.held, n * n)
        memory.add(level.compiled_g, n)


def _piece_source(piece: PieceCall) -> str:
    text = source_of(piece.compiled)
    if text is None:
        raise ExportError(f"the C of {piece.compiled.name()} is not known")
    return text


def _c_double(value: float) -> str:
    """A C99 literal of exactly ``value`` (a hexadecimal float, or NAN and INFINITY)."""
    if np.isnan(value):
        return "NAN"
    if np.isinf(value):
        return "INFINITY" if value > 0 else "-INFINITY"
    return float(value).hex()


def _target_note(parameter: Parameter) -> str:
    if not parameter.target:
        return ""
    if parameter.unset:
        return ";\n   a target: a step returns INVALID_INPUT until one is written"
    return ";\n   a target, written at init with its value at the export (keep_targets)"


def _first_step(parameter: Parameter) -> str:
    """The README's word on whether a step needs the parameter written first."""
    if not parameter.target:
        return ""
    return "yes" if parameter.unset else "given by the export"


def _setter(parameter: Parameter) -> str:
    return re.sub(r"\W", "_", f"{parameter.owner}_{parameter.name}")


def _table(kind: str, name: str, items: Any) -> str:
    return f"static const {kind} {name}[] = {{\n  " + ",\n  ".join(items) + "\n};"


_API = """/* {name}: a qpik controller exported as a C99 library (generated by qpik.export).

   The caller owns the workspace: allocate {name}_workspace_size() bytes (malloc, or
   static storage), call {name}_init once (it sets DAQP up, the only allocation; release
   with {name}_release), set the parameters, then call {name}_step every cycle: it
   allocates nothing and touches no global state, so that workspaces run side by side.
   A workspace must not be moved or copied after init. */
#ifndef {upper}_H
#define {upper}_H
#include <stddef.h>
#ifdef __cplusplus
extern "C" {{
#endif
#if defined(__GNUC__)
#define {upper}_API __attribute__((visibility("default")))
#else
#define {upper}_API
#endif
#define {upper}_NQ {n} /* joints: the length of q and qd */
/* status codes: OK, then as qpik's InvalidInputError, InfeasibleError, SolverError */
{statuses}

typedef struct {name}_workspace {name}_workspace;
{upper}_API size_t {name}_workspace_size(void);
{upper}_API int {name}_init({name}_workspace *ws);
/* {name}_init, after checking that the caller's block of `size` bytes holds a workspace:
   {upper}_INVALID_INPUT (nothing written) when it is smaller than {name}_workspace_size() */
{upper}_API int {name}_init_checked({name}_workspace *ws, size_t size);
{upper}_API void {name}_release({name}_workspace *ws);
/* owner: a task's or constraint's name; the values in the flat layout of
   owner.parameters[parameter] in Python; size: how many. {upper}_INVALID_INPUT, nothing
   written, for a wrong size or a value Python refuses there (each setter below says its
   rule: NaN and inf everywhere, a negative weight, a pose that is not rigid, ...);
   {upper}_UNKNOWN_PARAMETER for a name the library does not have */
{upper}_API int {name}_set_parameter({name}_workspace *ws, const char *owner, const char *parameter,
                                   const double *value, int size);
/* q: {n} joint positions; dt > 0 in s; qd: {n} joint rates written on {upper}_OK.
   {upper}_INVALID_INPUT (nothing written, nothing changed) until every target marked
   below has been written through this library (Controller.step raises "has no target
   yet"): the targets a task had in Python at the export count only when it was given
   keep_targets=True (see README.md).
   Where Controller.step softens or relaxes collision rows that the joints cannot meet in
   one step, this returns {upper}_INFEASIBLE (see README.md) */
{upper}_API int {name}_step({name}_workspace *ws, const double *q, double dt, double *qd);
{setters}
#ifdef __cplusplus
}}
#endif
#endif
"""

_CMAKE = """cmake_minimum_required(VERSION 3.10)
project({name} C)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# DAQP as one unit with the flags qpik's own build of it has, so that the answers are qpik's
set_source_files_properties(daqp/daqp.c PROPERTIES COMPILE_OPTIONS "{daqp_flags}")
add_library({name} SHARED {name}.c {pieces} daqp/daqp.c)
target_include_directories({name} PUBLIC ${{CMAKE_CURRENT_SOURCE_DIR}}
                           PRIVATE ${{CMAKE_CURRENT_SOURCE_DIR}}/daqp/include)
set_target_properties({name} PROPERTIES C_STANDARD 99 C_EXTENSIONS ON C_VISIBILITY_PRESET hidden
                      POSITION_INDEPENDENT_CODE ON)
target_compile_definitions({name} PRIVATE CASADI_SYMBOL_EXPORT=)
target_link_libraries({name} PRIVATE m)
"""

_README = """# {name}

A qpik controller for `{robot}` ({n} joints), exported by `qpik.export` as a C99 library
that needs no Python: the compiled problem and rows (`{name}_piece*.c`), qpik's step
(`{name}.c`), and DAQP (`daqp/`, MIT licence in `daqp/LICENSE`).

Build: `cmake -B build && cmake --build build` (a shared library `lib{name}`), or compile
every `.c` here and `daqp/daqp.c` (all of DAQP as one unit) with `-Idaqp/include`, the
latter with `{daqp_flags}`: the flags of qpik's own build of DAQP, so that the
library's commands are `Controller.step`'s.

```c
#include "{name}.h"
size_t size = {name}_workspace_size();
{name}_workspace *ws = malloc(size);
{name}_init_checked(ws, size);          /* sets DAQP up, the one allocation ({name}_init(ws)
                                           without the size check) */
{name}_set_parameter(ws, "frame_task_0", "target", pose, 16);  /* or a typed setter */
int status = {name}_step(ws, q, 0.001, qd);  /* no allocation, no global state */
{name}_release(ws);
free(ws);
```

`{name}_step` returns `{upper}_OK` (0) or a status mirroring qpik's errors:
`INVALID_INPUT` (NaN or inf in q, dt <= 0, a task without a target yet), `INFEASIBLE`
(no joint rate satisfies the constraints), `SOLVER_ERROR`. On an error `qd` is left as
it was and the last command the library remembers is unchanged.

Targets: as `Controller.step` raises for a task that has no target yet, `{name}_step`
returns `INVALID_INPUT` until every parameter marked "yes" below has been written
through `{name}_set_parameter` or its typed setter. A target the task had in Python
when it was exported does not count unless the export was given `keep_targets=True`
(then "given by the export"): the library starts in another program, at a time and a
pose the export did not see, and a target left over from the exporting session would
drive the arm towards a pose nobody asked for.

Values: a setter checks what Python checks where the value is written (the rule
column) and returns `INVALID_INPUT`, writing nothing, for a value Python refuses: NaN or
inf, a negative weight, lm_damping or distance, a gain below 0 other than -1 (the
encoding of `None`, 1/dt), a pose whose rotation is not orthonormal with det +1 or
whose last row is not (0, 0, 0, 1), to the tolerance of `qpik._checks.rigid_transform`.

What the library does not do that `Controller.step` does: it does not estimate a moving
obstacle's twist from its poses, so it refuses to guess: write an obstacle's `twist`
after each new `pose` (zeros for a jump); a step after a pose that changed without a
twist written after it returns `INVALID_INPUT` and changes nothing. It does not soften
collision rows that the joints cannot meet in one step (it returns `INFEASIBLE` where
Python softens them). `{name}_init` starts as a new controller of the same parts would,
with the parameters as exported (its targets still to write, unless `keep_targets`: see
Targets): no last command (acceleration limits start from rest), whatever the exported
controller had stepped through.

Parameters (the flat layout of `owner.parameters[name]` in Python):

| owner | parameter | values | rule | needed before a step |
|-------|-----------|--------|------|----------------------|
{parameters}
"""
