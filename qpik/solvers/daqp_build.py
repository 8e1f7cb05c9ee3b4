"""DAQP compiled from qpik's copy of its sources (``qpik/solvers/daqp``: DAQP 0.11.0,
unchanged, MIT licence), the one build both the native step and an exported library use.

The daqp package's own library is compiled with ``-fassociative-math``, which lets the
compiler reorder sums: another compiler, or another version, rounds them otherwise, and
on the ill-conditioned QPs of a hierarchy in contact (the soft hold, collision rows) that
came to 1e-10 rad/s between the package's DAQP and the same sources compiled here. So
qpik compiles DAQP itself, once per machine and cached like the compiled problems, as
one unit (:func:`unity_source`) with DAQP's own flags, and an export compiles the same
unit with the same flags; without a compiler the daqp package's library is used.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

from qpik.compiled import shared_library

# DAQP's flags (its setup.py), and qpik's -fno-semantic-interposition (compiled.py),
# written out so that an export passes the very same
FLAGS: tuple[str, ...] = ("-O3", "-fno-semantic-interposition", "-DPROFILING", "-fassociative-math")
FLAGS += ("-fno-signed-zeros", "-fno-trapping-math")


def folder() -> Path:
    """Where qpik's copy of DAQP's sources is (``src/``, ``include/``, ``LICENSE``)."""
    return Path(__file__).resolve().parent / "daqp"


def unity_source(prefix: str) -> str:
    """One C unit that includes every source file of DAQP, each as ``PREFIX + src/NAME.c``."""
    names = sorted(p.name for p in (folder() / "src").glob("*.c"))
    return "".join(f'#include "{prefix}src/{name}"\n' for name in names)


@functools.cache
def shared_daqp() -> Path | None:
    """DAQP compiled here (cached), or None without a compiler."""
    root = folder()
    digest = hashlib.sha256()
    for path in sorted((*root.glob("src/*.c"), *root.glob("include/*.h"))):
        digest.update(path.read_bytes())
    source = f"/* DAQP {digest.hexdigest()[:16]} */\n" + unity_source(f"{root}/")
    return shared_library("qpik_daqp", source, (*FLAGS, "-I", str(root / "include")))
