"""Fast evaluation of CasADi functions: C code compiled once and cached, buffers bound once.

:class:`CompiledFunction` binds preallocated numpy arrays to every input and
output of a CasADi ``Function`` through CasADi's buffer interface, so a call is
"write inputs in place, trigger, read outputs in place": no argument conversion,
no allocation. With a C compiler on the machine the function is first turned
into C, compiled with ``-O3`` into a shared library and loaded with
``casadi.external``; the library is cached on disk under a hash of the generated
code, so the same model compiles once per machine (:mod:`qpik.cache`: written
atomically, checked against its recorded size and checksum before it is loaded,
rebuilt when damaged). Without a compiler (or with ``QPIK_JIT=0``) the same buffers
drive CasADi's virtual machine; a fallback that was not asked for is said once.

Environment: ``QPIK_JIT=0`` disables compilation; ``QPIK_CACHE_DIR`` moves the
cache (default ``$XDG_CACHE_HOME/qpik`` or ``~/.cache/qpik``); ``CC`` picks the compiler.
"""

from __future__ import annotations

import copy
import ctypes
import functools
import hashlib
import importlib.machinery
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import threading
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from types import ModuleType
from typing import Literal

import casadi as ca
import numpy as np

from qpik import cache

Mode = Literal["compiled", "vm"]
# -fno-semantic-interposition: CasADi's helpers (casadi_fmax, casadi_copy, ...) are global
# functions, which a shared library must otherwise call through the PLT and may not
# inline; on the collision rows that call was a large share of the time
# (benchmarks/collision.py)
_FLAGS = ("-O3", "-fno-semantic-interposition", "-fPIC", "-shared")


def compiler() -> str | None:
    """The C compiler qpik will use, or None (none found, or ``QPIK_JIT=0``)."""
    if os.environ.get("QPIK_JIT", "1") == "0":
        return None
    return shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")


_building = threading.Lock()  # one build at a time in a process: a library is compiled once


def shared_library(name: str, source: str, flags: Sequence[str] = ()) -> Path | None:
    """C ``source`` compiled into a shared library, cached on disk (:mod:`qpik.cache`) under
    a hash of the source, the flags, CasADi's version and the platform; a library found
    there is checked before it is returned, and rebuilt when damaged. None when there is
    no compiler or the build fails (said once). ``flags`` go to the compiler after the
    default ones (``_FLAGS``)."""
    compiler_path = _compiler_for_a_build()
    if compiler_path is None:
        return None
    options = (*_FLAGS, *flags)
    stamp = " ".join((*options, ca.CasadiMeta.version(), cache.platform_tag()))
    filename = f"{name}_{hashlib.sha256((source + stamp).encode()).hexdigest()[:24]}.so"
    with _building:
        found = cache.find(filename)
        if found is not None:
            return found
        data = _compile(compiler_path, options, name, source)
        return None if data is None else cache.store(filename, data)


def loaded_library(name: str, source: str, flags: Sequence[str] = ("-O3",)) -> ctypes.CDLL | None:
    """:func:`shared_library` loaded with ctypes; None without a compiler, a build, or a
    library the loader accepts."""
    library = shared_library(name, source, flags)
    if library is None:
        return None
    try:
        return ctypes.CDLL(str(library))
    except OSError:
        return None


def python_extension(name: str, source: str) -> ModuleType | None:
    """C ``source`` that defines the CPython extension module ``name`` (its
    ``PyInit_<name>``), compiled against this Python's and numpy's headers (both included
    before ``source``, then ``native/usual_array.c``, the array check the extensions share),
    cached as :func:`shared_library` caches, and imported; None without a compiler, the
    headers, a build or a loadable module, or in a Python without the GIL (qpik's
    extension functions rely on holding it)."""
    include, numpy_include = sysconfig.get_paths().get("include"), np.get_include()
    gil = getattr(sys, "_is_gil_enabled", lambda: True)()
    headers = include is not None and Path(include, "Python.h").is_file()
    if not gil or not headers or not Path(numpy_include, "numpy", "arrayobject.h").is_file():
        return None
    code = "#define PY_SSIZE_T_CLEAN\n#include <Python.h>\n"
    code += "#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION\n#include <numpy/arrayobject.h>\n"
    code += native_source("qpik", "usual_array.c")  # the array check every extension shares
    tag = f"{sysconfig.get_config_var('EXT_SUFFIX')} numpy {np.__version__}"
    flags = (f"-I{include}", f"-I{numpy_include}", f'-DQPIK_ABI_TAG="{tag}"')
    library = shared_library(name, code + source, flags)
    if library is None:
        return None
    loader = importlib.machinery.ExtensionFileLoader(name, str(library))
    spec = importlib.util.spec_from_loader(name, loader)
    if spec is None:
        return None
    try:
        module = importlib.util.module_from_spec(spec)
        loader.exec_module(module)
    except ImportError:
        return None
    return module


def _compiler_for_a_build() -> str | None:
    """:func:`compiler`, saying once that there is none unless ``QPIK_JIT=0`` asked for that."""
    found = compiler()
    if found is None and os.environ.get("QPIK_JIT", "1") != "0":
        cache.say_once(
            "compiler",
            "qpik: no C compiler found (CC, cc, gcc): compiled functions run in CasADi's virtual "
            "machine instead (the same numbers, several times slower; QPIK_JIT=0 asks for that "
            "and silences this)",
        )
    return found


def _compile(compiler_path: str, options: Sequence[str], name: str, source: str) -> bytes | None:
    """The shared library ``source`` compiles to, or None (said once)."""
    with tempfile.TemporaryDirectory(prefix="qpik-") as tmp:
        code, library = Path(tmp, f"{name}.c"), Path(tmp, "lib.so")
        try:
            code.write_text(source)
            subprocess.run(
                [compiler_path, *options, "-o", str(library), str(code)],
                check=True,
                capture_output=True,
                timeout=300,
            )
            return library.read_bytes()
        except (OSError, subprocess.SubprocessError) as exc:
            detail = getattr(exc, "stderr", b"") or b""
            first = detail.decode(errors="replace").strip().splitlines()[:1] or [str(exc)]
            cache.say_once(
                "compile",
                f"qpik: compiling {name} failed ({first[0]}); what it holds runs in CasADi's "
                "virtual machine (the same numbers, several times slower)",
            )
            return None


@functools.cache
def native_source(package: str, filename: str) -> str:
    """The text of the C file ``native/FILENAME`` shipped as package data in ``package``
    (a dotted name, such as ``"qpik.mpc"``)."""
    return resources.files(package).joinpath("native", filename).read_text()


# C99's fmax/fmin are library calls unless NaNs are ruled out (-ffinite-math-only, which
# qpik cannot use: its bounds are ±inf). These inline versions keep their NaN rule (a
# NaN argument yields the other one) and differ from them at most in the sign of a zero.
_INLINE_MINMAX = """#include <math.h>
static inline double qpik_fmax(double x, double y) { return (x > y || y != y) ? x : y; }
static inline double qpik_fmin(double x, double y) { return (x < y || y != y) ? x : y; }
#define fmax qpik_fmax
#define fmin qpik_fmin
"""


# hand-written C functions that generated code may call (CasADi externals), by name: the
# library they share and their own code
_SOURCES: dict[str, tuple[str, str]] = {}


def register_source(name: str, library: str, own: str) -> None:
    """Declare the C of the external function ``name``: ``library`` (code it shares with
    others, included once per compiled unit) and ``own`` (its definition). Generated code
    that calls ``name`` is compiled with both (:func:`generated_source`)."""
    _SOURCES[name] = (library, own)


def generated_source(*functions: ca.Function) -> str:
    """CasADi's C code for ``functions``: for each, ``int NAME(const casadi_real** arg,
    casadi_real** res, casadi_int* iw, casadi_real* w, int mem)`` with its interface
    (``NAME_work``, ``NAME_sparsity_in``, ...), and their helpers, no header; ``fmax``
    and ``fmin`` inline; then the C of every registered external they call."""
    with tempfile.TemporaryDirectory(prefix="qpik-") as tmp:
        name = f"{functions[0].name()}.c"
        generator = ca.CodeGenerator(name, {"with_header": False})
        for function in functions:
            generator.add(function)
        generator.generate(tmp + os.sep)
        code = Path(tmp, name).read_text()
    called = [k for k in sorted(_SOURCES) if f"int {k}(const casadi_real** arg" in code]
    libraries = dict.fromkeys(_SOURCES[k][0] for k in called)
    return _INLINE_MINMAX + code + "".join(libraries) + "".join(_SOURCES[k][1] for k in called)


C_TYPES = """#ifndef casadi_real
#define casadi_real double
#endif
#ifndef casadi_int
#define casadi_int long long int
#endif
#ifndef CASADI_SYMBOL_EXPORT
#define CASADI_SYMBOL_EXPORT __attribute__((visibility("default")))
#endif
"""  # what CasADi's generated code defines, for hand-written C with its interface alone


def c_interface(
    name: str, inputs: Sequence[tuple[str, int, int]], outputs: Sequence[tuple[str, int, int]]
) -> str:
    """C for CasADi's interface to a hand-written function ``NAME`` of dense inputs and
    outputs, each given as (name, rows, columns): ``NAME_n_in``, ``NAME_n_out``,
    ``NAME_name_in``, ``NAME_name_out``, ``NAME_sparsity_in`` and ``NAME_sparsity_out``
    (a dense pattern is ``{rows, columns, 1}``). ``NAME`` itself and ``NAME_work`` are the
    caller's."""

    def block(kind: str, items: Sequence[tuple[str, int, int]]) -> str:
        names = ", ".join(f'"{label}"' for label, _, _ in items) or "0"
        shapes = ", ".join(f"{{{rows}, {cols}, 1}}" for _, rows, cols in items) or "{0, 0, 1}"
        count = len(items)
        return (
            f"CASADI_SYMBOL_EXPORT casadi_int {name}_n_{kind}(void) {{ return {count}; }}\n"
            f"CASADI_SYMBOL_EXPORT const char* {name}_name_{kind}(casadi_int i) {{\n"
            f"  static const char* names[] = {{{names}}};\n"
            f"  return i >= 0 && i < {count} ? names[i] : 0;\n}}\n"
            f"CASADI_SYMBOL_EXPORT const casadi_int* {name}_sparsity_{kind}(casadi_int i) {{\n"
            f"  static const casadi_int shapes[][3] = {{{shapes}}};\n"
            f"  return i >= 0 && i < {count} ? shapes[i] : 0;\n}}\n"
        )

    return block("in", inputs) + block("out", outputs)


def compiled_library(name: str, functions: Sequence[ca.Function], extra: str = "") -> ca.Function | None:
    """The C code of ``functions`` and ``extra`` (C that may call them, and may itself
    export a function ``name`` through CasADi's C interface) compiled into one cached
    library and loaded as the function ``name``; None when that is not possible."""
    if _compiler_for_a_build() is None:
        return None
    source = generated_source(*functions) + extra
    library = shared_library(name, source)
    if library is None:
        return None
    try:
        return external(name, library, source)
    except RuntimeError as exc:
        cache.say_once(
            "external",
            f"qpik: {library} holds no function {name} ({_first_line(exc)}); it runs in CasADi's "
            "virtual machine (the same numbers, several times slower)",
        )
        return None


def external(name: str, library: Path, source: str) -> ca.Function:
    """The function ``name`` of the compiled ``library``, loaded by CasADi and marked with
    where it lives and the C ``source`` it was compiled from (:func:`library_of`,
    :func:`source_of`); RuntimeError when the library has no such function."""
    function = ca.external(name, str(library))
    function.qpik_library = (str(library), name)  # type: ignore[attr-defined]
    function.qpik_source = source  # type: ignore[attr-defined]
    return function


def library_of(function: ca.Function | None) -> tuple[str, str] | None:
    """``(shared library, symbol)`` of a function loaded by :func:`external`, else None: what
    C that calls it directly (:mod:`qpik.native_step`) needs to find it."""
    return getattr(function, "qpik_library", None)


def source_of(function: ca.Function | None) -> str | None:
    """The C source of a function loaded by :func:`external` (what an export compiles
    again, :mod:`qpik.standalone`), else None."""
    return getattr(function, "qpik_source", None)


def _first_line(exc: Exception) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def dense_function(name: str, inputs: list[ca.SX], outputs: Mapping[str, ca.SX | ca.DM]) -> ca.Function:
    """A CasADi function ready for :class:`CompiledFunction`: column-vector inputs, named
    dense outputs.

    Matrix outputs are stored transposed, so that CasADi's column-major result is
    the row-major (C-ordered) matrix numpy uses: reading or copying it costs no
    transposition.
    """
    for x in inputs:
        if not x.is_column():
            raise ValueError(f"inputs of {name!r} must be column vectors, got shape {x.shape}")
    identifier = re.sub(r"\W", "_", name)  # the name becomes a C symbol
    return ca.Function(
        identifier,
        inputs,
        [ca.densify(out).T for out in outputs.values()],
        [f"i{i}" for i in range(len(inputs))],
        list(outputs),
    )


class CompiledFunction:
    """A CasADi function with numpy buffers bound to all its inputs and outputs.

    Built from :func:`dense_function`: ``inputs[i]`` are 1-D arrays, ``outputs[name]``
    C-ordered 2-D arrays shaped like the original outputs (a column is (rows, 1);
    take ``out[:, 0]`` for a 1-D view). Fill the inputs in place (``x[...] = value``),
    call the object (or its ``trigger``), read the outputs in place.

    ``inputs`` may bind existing arrays (``None`` entries get fresh ones): another
    function's output buffer, say, so that chaining two functions copies nothing;
    ``outputs`` likewise (a contiguous block of another function's output, which this
    one then overwrites). Bound arrays must stay alive and in place as long as this
    object.

    ``repeat=N`` evaluates the function N times per call (CasADi's ``map``, over the
    compiled code, which is the same for every N): fresh inputs are then (N, size)
    arrays, one row per evaluation, and fresh outputs (N, rows, cols).

    ``native`` builds a compiled form of ``function`` its own way (same inputs and
    outputs; None when it cannot), tried before CasADi's code generation.
    """

    def __init__(
        self,
        function: ca.Function,
        jit: bool = True,
        inputs: list[np.ndarray | None] | None = None,
        outputs: Sequence[np.ndarray | None] | None = None,
        repeat: int | None = None,
        native: Callable[[], ca.Function | None] | None = None,
    ) -> None:
        compiled = None
        if jit:
            compiled = native() if native is not None else None
            compiled = compiled or compiled_library(function.name(), [function])
            if compiled is not None and not _same_interface(compiled, function):
                cache.say_once(
                    "interface",
                    f"qpik: the compiled {function.name()} does not have the function's inputs and "
                    "outputs; it runs in CasADi's virtual machine (the same numbers, several times slower)",
                )
                compiled = None
        self.mode: Mode = "compiled" if compiled is not None else "vm"
        self.compiled: ca.Function | None = compiled  # the compiled form (None: the virtual machine)
        runner = compiled if compiled is not None else function
        lead: tuple[int, ...] = ()
        if repeat is not None:
            runner, lead = runner.map(repeat, "serial"), (repeat,)
        self.function = function if repeat is None else runner
        self._source, self._runner, self._lead = function, runner, lead
        self._bind(inputs, outputs)

    def _bind(
        self, inputs: Sequence[np.ndarray | None] | None, outputs: Sequence[np.ndarray | None] | None
    ) -> None:
        """Give every input and output an array (the given one, or a fresh one) and bind them
        to a new buffer of the runner (its own work memory)."""
        function, runner, lead = self._source, self._runner, self._lead
        given = inputs or [None] * function.n_in()
        self.inputs = [
            np.zeros((*lead, function.numel_in(i))) if array is None else _bindable(array, runner.numel_in(i))
            for i, array in enumerate(given)
        ]
        given_out = outputs or [None] * function.n_out()
        self.outputs = {
            function.name_out(i): _row_major(function.sparsity_out(i), lead)
            if array is None
            else _bindable(array, runner.numel_out(i))
            for i, array in enumerate(given_out)
        }
        self._buffer, self.trigger = runner.buffer()
        for i, array in enumerate(self.inputs):
            self._buffer.set_arg(i, memoryview(array.reshape(-1)))  # type: ignore[call-arg, arg-type]
        for i, array in enumerate(self.outputs.values()):
            self._buffer.set_res(i, memoryview(array.reshape(-1)))  # type: ignore[call-arg, arg-type]

    def clone(self, inputs: Sequence[np.ndarray | None] | None = None) -> CompiledFunction:
        """The same compiled code with its own work memory and arrays (``inputs`` binds given
        ones, as the constructor's): what another thread evaluates with (nothing is
        compiled or loaded)."""
        twin = copy.copy(self)
        twin._bind(inputs, None)
        return twin

    def __call__(self) -> None:
        self.trigger()

    def __repr__(self) -> str:
        return f"CompiledFunction({self.function.name()!r}, mode={self.mode!r})"


def _same_interface(compiled: ca.Function, function: ca.Function) -> bool:
    """Whether ``compiled`` takes and gives what ``function`` does (counts and sparsities)."""
    if (compiled.n_in(), compiled.n_out()) != (function.n_in(), function.n_out()):
        return False
    return all(compiled.sparsity_in(i) == function.sparsity_in(i) for i in range(function.n_in())) and all(
        compiled.sparsity_out(i) == function.sparsity_out(i) for i in range(function.n_out())
    )


def _bindable(array: np.ndarray, size: int) -> np.ndarray:
    if array.dtype != np.float64 or not array.flags.c_contiguous or array.size != size:
        raise ValueError(f"a bound input must be a contiguous float64 array of {size} values")
    return array


def _row_major(transposed: ca.Sparsity, lead: tuple[int, ...] = ()) -> np.ndarray:
    """Output buffer for a matrix stored transposed: (rows, cols) of the original, C-ordered
    (after ``lead``, the number of evaluations of a repeated function)."""
    if not transposed.is_dense():
        raise ValueError("CompiledFunction needs dense outputs; build with dense_function")
    cols, rows = transposed.size1(), transposed.size2()
    return np.zeros((*lead, rows, cols))
