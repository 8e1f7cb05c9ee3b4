"""An exported library (:func:`qpik.export`) built with the system C compiler, without
CMake: as a shared library (:func:`shared`), or linked statically into a program with a C
``main`` of its own (:func:`program`), with the flags the export's ``CMakeLists.txt``
gives (DAQP as one unit with qpik's flags for it, everything else at -O3, every symbol
but the API hidden)."""

from __future__ import annotations

import subprocess
from collections.abc import Sequence
from pathlib import Path

from qpik.compiled import compiler
from qpik.exceptions import ExportError
from qpik.solvers import daqp_build

FLAGS = ("-O3", "-std=gnu99", "-fPIC", "-fvisibility=hidden", "-DCASADI_SYMBOL_EXPORT=")


def _cc() -> str:
    found = compiler()
    if found is None:
        raise ExportError("no C compiler (CC, cc, gcc) to build the exported library with")
    return found


def daqp_object(directory: Path, out: Path) -> Path:
    """DAQP compiled from the export in ``directory`` into the object ``out``."""
    include = ["-I", str(directory / "daqp" / "include")]
    unit = str(directory / "daqp" / "daqp.c")
    subprocess.run([_cc(), "-fPIC", *daqp_build.FLAGS, *include, "-c", unit, "-o", str(out)], check=True)
    return out


def _own_sources(directory: Path) -> list[str]:
    return [str(p) for p in sorted(directory.glob("*.c"))]


def _include(directory: Path) -> list[str]:
    return ["-I", str(directory), "-I", str(directory / "daqp" / "include")]


def shared(directory: Path, out: Path, daqp: Path | None = None) -> Path:
    """The export in ``directory`` as the shared library ``out`` (DAQP's object ``daqp``,
    compiled here when None)."""
    daqp = daqp or daqp_object(directory, out.with_suffix(".daqp.o"))
    sources = [*_own_sources(directory), str(daqp)]
    subprocess.run(
        [_cc(), *FLAGS, "-shared", *_include(directory), *sources, "-o", str(out), "-lm"], check=True
    )
    return out


def program(
    directory: Path, name: str, main: Path, out: Path, daqp: Path | None = None, flags: Sequence[str] = ()
) -> Path:
    """The export ``name`` in ``directory`` linked with the C file ``main`` (which sees the
    library's header, included first, and ``NAME`` defined as the library's name) into
    the program ``out``; ``flags`` go to the compiler and linker."""
    daqp = daqp or daqp_object(directory, out.with_suffix(".daqp.o"))
    header = ["-include", str(directory / f"{name}.h"), f"-DNAME={name}"]
    sources = [*_own_sources(directory), str(main), str(daqp)]
    command = [_cc(), *FLAGS, *_include(directory), *header, *sources, *flags, "-o", str(out), "-lm"]
    subprocess.run(command, check=True)
    return out
