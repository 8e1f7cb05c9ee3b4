"""The disk cache of compiled libraries, made so that nothing in it can hurt the process.

A library is stored as two files in the cache folder: ``NAME_KEY.so`` and its record
``NAME_KEY.so.record`` (its size in bytes and SHA-256, written when it was built). Both
are written atomically: into a temporary file in the same folder, then renamed over the
old one, the record first, so that a reader never sees half a file and an artefact never
outlives its record. Before a library is loaded it must match its record (size, then
checksum), be a complete ELF file (every segment and the section table inside it: a
truncated library would fault when mapped) and load in this process. An artefact that
fails any of these (truncated, empty, garbage, built for another machine, no record) is
rebuilt; a folder that cannot be written is replaced, for this process, by a private
temporary one. Each of these is said once per process (:class:`~qpik.exceptions.CacheWarning`).
The checks guard against damage, not malice: the cache holds code that runs in the process,
so it must be a folder only its user writes.

The key of a library hashes its C source, the compiler flags, CasADi's version, the
platform and :data:`LAYOUT` (the version of this scheme), so that artefacts of other
machines, versions or layouts are never looked up at all.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import hashlib
import os
import platform
import shutil
import struct
import sys
import tempfile
import threading
import warnings
from pathlib import Path

from qpik.exceptions import CacheWarning

LAYOUT = 2  # the version of this scheme: artefacts of another layout have other names
_RECORD = ".record"

_said: set[str] = set()  # the causes already said in this process
_verified: dict[str, tuple[int, int, int]] = {}  # path → (inode, size, mtime) checked and loaded
_private: list[Path] = []  # this process's temporary cache, once made
_lock = threading.Lock()


def cache_dir() -> Path:
    """The folder of compiled libraries: ``$QPIK_CACHE_DIR``, else ``$XDG_CACHE_HOME/qpik``,
    else ``~/.cache/qpik``."""
    root = os.environ.get("QPIK_CACHE_DIR")
    if root:
        return Path(root)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "qpik"


def platform_tag() -> str:
    """What a library's key says about where it was built."""
    return f"{sys.platform}-{platform.machine()}-layout{LAYOUT}"


def say_once(cause: str, message: str) -> None:
    """Warn (:class:`~qpik.exceptions.CacheWarning`) the first time ``cause`` happens in this
    process only."""
    with _lock:
        if cause in _said:
            return
        _said.add(cause)
    warnings.warn(message, CacheWarning, stacklevel=3)


def find(filename: str) -> Path | None:
    """The stored library ``filename`` that passes every check (see the module docstring),
    from the cache folder or this process's private one; None when there is none, after
    saying once that a damaged one is to be rebuilt."""
    for folder in (cache_dir(), *_private):
        path = folder / filename
        problem = _problem(path)
        if problem is None:
            return path
        if problem != "missing":
            say_once(
                "damaged",
                f"qpik: the compiled library {path} is damaged ({problem}); it is rebuilt "
                "(and so is any other damaged one, without another word)",
            )
    return None


def store(filename: str, data: bytes) -> Path | None:
    """Write the library ``data`` as ``filename`` with its record, atomically, into the cache
    folder (or, when that cannot be written, into this process's private temporary cache,
    said once); the stored path once it passes every check, else None."""
    folder = cache_dir()
    try:
        path = _write(folder, filename, data)
    except OSError as exc:
        private = _private_folder()
        if private is None:
            say_once("unwritable", f"qpik: cannot write the compile cache {folder} ({_reason(exc)})")
            return None
        say_once(
            "unwritable",
            f"qpik: cannot write the compile cache {folder} ({_reason(exc)}); this process compiles "
            f"into a private temporary cache, {private} (set QPIK_CACHE_DIR to a writable folder "
            "to keep its libraries)",
        )
        try:
            path = _write(private, filename, data)
        except OSError:
            return None
    problem = _problem(path)
    if problem is not None:
        say_once("unloadable", f"qpik: the library just built, {path}, does not load ({problem})")
        return None
    return path


def _write(folder: Path, filename: str, data: bytes) -> Path:
    """``data`` and its record into ``folder``, each through a temporary file renamed into
    place (the record first)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / filename
    record = f"{len(data)} {hashlib.sha256(data).hexdigest()}\n".encode()
    _replace(folder, path.with_name(filename + _RECORD), record)
    _replace(folder, path, data)
    return path


def _replace(folder: Path, path: Path, data: bytes) -> None:
    descriptor, staged = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(descriptor, "wb") as out:
            out.write(data)
        os.chmod(staged, 0o644)
        os.replace(staged, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(staged)
        raise


def _problem(path: Path) -> str | None:
    """None when the library at ``path`` matches its record, is a complete ELF file (where
    libraries are ELF) and loads; ``"missing"`` when there is none; else what is wrong."""
    try:
        status = path.stat()
    except (FileNotFoundError, NotADirectoryError):  # nothing there (or no folder at all)
        return "missing"
    except OSError as exc:
        return f"cannot be read: {_reason(exc)}"
    stamp = (status.st_ino, status.st_size, status.st_mtime_ns)
    key = str(path)
    if _verified.get(key) == stamp:
        return None
    try:
        data = path.read_bytes()
        record = path.with_name(path.name + _RECORD).read_text(errors="replace").split()
    except FileNotFoundError:
        return "no record of its build"
    except OSError as exc:
        return f"cannot be read: {_reason(exc)}"
    if len(record) != 2 or not record[0].isdigit():
        return "its record is unreadable"
    if len(data) != int(record[0]):
        return f"{len(data)} bytes where {record[0]} were built"
    if hashlib.sha256(data).hexdigest() != record[1]:
        return "its content differs from what was built"
    incomplete = _elf_incomplete(data) if sys.platform.startswith("linux") else None
    if incomplete is not None:
        return incomplete
    try:
        ctypes.CDLL(str(path))
    except OSError as exc:
        return f"it does not load: {exc}"
    _verified[key] = stamp
    return None


def _elf_incomplete(data: bytes) -> str | None:
    """What makes ``data`` no complete ELF shared library (its program and section headers,
    and every segment, inside the file), or None."""
    if len(data) < 64 or data[:4] != b"\x7fELF" or data[4] not in (1, 2) or data[5] not in (1, 2):
        return "not an ELF library"
    wide, order = data[4] == 2, "<" if data[5] == 1 else ">"
    if wide:
        phoff, shoff = struct.unpack_from(order + "QQ", data, 32)
        phentsize, phnum, shentsize, shnum = struct.unpack_from(order + "HHHH", data, 54)
        segment = order + "IIQQQQ"  # type, flags, offset, vaddr, paddr, filesz
    else:
        phoff, shoff = struct.unpack_from(order + "II", data, 28)
        phentsize, phnum, shentsize, shnum = struct.unpack_from(order + "HHHH", data, 42)
        segment = order + "IIIII"  # type, offset, vaddr, paddr, filesz
    size = len(data)
    if phoff + phnum * phentsize > size or shoff + shnum * shentsize > size:
        return "its headers lie past its end (truncated)"
    if phentsize < struct.calcsize(segment):
        return "its program headers are malformed"
    for k in range(phnum):
        fields = struct.unpack_from(segment, data, phoff + k * phentsize)
        offset, filesz = (fields[2], fields[5]) if wide else (fields[1], fields[4])
        if offset + filesz > size:
            return "a segment lies past its end (truncated)"
    return None


def _private_folder() -> Path | None:
    """This process's temporary cache (made once, removed when the process that made it
    exits; a forked child leaves it alone), or None when no temporary folder can be made."""
    with _lock:
        if not _private:
            try:
                folder = Path(tempfile.mkdtemp(prefix="qpik-cache-"))
            except OSError:
                return None
            atexit.register(_remove, folder, os.getpid())
            _private.append(folder)
        return _private[0]


def _remove(folder: Path, owner: int) -> None:
    """Remove the private cache at exit, in the process that made it only."""
    if os.getpid() == owner:
        shutil.rmtree(folder, ignore_errors=True)


def _reason(exc: OSError) -> str:
    """An OS error in a few words, with the file it concerns."""
    words = exc.strerror or str(exc)
    return words if exc.filename is None else f"{words}: {exc.filename}"
