"""The struct layouts qpik's DAQP driver writes by hand (:mod:`qpik.solvers.daqp_native`)
against the ones they mirror.

The daqp wheel ships no C header, but its library carries its debug information
(DWARF): ``readelf`` prints the members and offsets of ``DAQPProblem`` and
``DAQPResult``, and the size of ``DAQPWorkspace``, as DAQP itself was compiled. The
driver's own ``qpik_daqp`` struct is compiled and asked for its offsets. Each test is
skipped where its tool (readelf and that information, or a C compiler) is missing.
"""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess

import pytest

from qpik.compiled import C_TYPES, compiler, native_source, shared_library
from qpik.solvers import daqp_native

_DIE = re.compile(r"^\s*<(\d+)><([0-9a-f]+)>: Abbrev Number: \d+ \((DW_TAG_\w+)\)")
_ATTRIBUTE = re.compile(r"^\s*<[0-9a-f]+>\s+(DW_AT_\w+)\s*: (.*)$")


class _Entry:
    """One debugging information entry: its tag, depth, attributes and children."""

    def __init__(self, tag: str, depth: int) -> None:
        self.tag, self.depth = tag, depth
        self.attributes: dict[str, str] = {}
        self.children: list[_Entry] = []

    @property
    def name(self) -> str | None:
        value = self.attributes.get("DW_AT_name")
        return None if value is None else value.rsplit(": ", 1)[-1].strip()

    def number(self, attribute: str) -> int:
        return int(self.attributes[attribute].split()[0], 0)


def _entries(library: str) -> dict[int, _Entry]:
    """Every entry of the library's ``.debug_info``, by offset."""
    dump = subprocess.run(
        ["readelf", "--debug-dump=info", library], capture_output=True, text=True, check=True, timeout=120
    ).stdout
    entries: dict[int, _Entry] = {}
    open_entries: list[_Entry] = []
    current: _Entry | None = None
    for line in dump.splitlines():
        found = _DIE.match(line)
        if found:
            depth = int(found.group(1))
            current = _Entry(found.group(3), depth)
            entries[int(found.group(2), 16)] = current
            del open_entries[depth:]
            if open_entries:
                open_entries[-1].children.append(current)
            open_entries.append(current)
            continue
        attribute = _ATTRIBUTE.match(line)
        if attribute and current is not None:
            current.attributes[attribute.group(1)] = attribute.group(2)
    return entries


def _struct(entries: dict[int, _Entry], typedef: str) -> _Entry:
    """The structure a typedef of that name stands for."""
    named = next(e for e in entries.values() if e.tag == "DW_TAG_typedef" and e.name == typedef)
    return entries[int(named.attributes["DW_AT_type"].strip("<>"), 16)]


@pytest.fixture(scope="module")
def daqp_entries() -> dict[int, _Entry]:
    daqp = pytest.importorskip("daqp")
    if shutil.which("readelf") is None:
        pytest.skip("no readelf to read DAQP's debug information")
    entries = _entries(daqp.__file__)
    if not any(e.tag == "DW_TAG_typedef" and e.name == "DAQPProblem" for e in entries.values()):
        pytest.skip("this DAQP library carries no debug information")
    return entries


@pytest.mark.parametrize(
    ("typedef", "mirror"), [("DAQPProblem", daqp_native._Problem), ("DAQPResult", daqp_native._Result)]
)
def test_daqp_structs_match_its_debug_information(
    daqp_entries: dict[int, _Entry], typedef: str, mirror: type[ctypes.Structure]
) -> None:
    struct = _struct(daqp_entries, typedef)
    members = [(m.name, m.number("DW_AT_data_member_location")) for m in struct.children]
    mirrored = [(name, getattr(mirror, name).offset) for name, _ in mirror._fields_]
    assert mirrored == members
    assert ctypes.sizeof(mirror) == struct.number("DW_AT_byte_size")


def test_the_workspace_buffer_holds_daqps_workspace(daqp_entries: dict[int, _Entry]) -> None:
    workspace = _struct(daqp_entries, "DAQPWorkspace").number("DW_AT_byte_size")
    assert 0 < workspace <= daqp_native._WORKSPACE_BYTES


def test_the_driver_struct_matches_its_mirror() -> None:
    if compiler() is None:
        pytest.skip("no C compiler")
    fields = [name for name, _ in daqp_native._Call._fields_]
    report = "".join(
        f"  offsets[{i}] = (long)offsetof(qpik_daqp, {name});\n" for i, name in enumerate(fields)
    )
    report += f"  offsets[{len(fields)}] = (long)sizeof(qpik_daqp);\n"
    source = C_TYPES + "#include <stddef.h>\n" + native_source("qpik.solvers", "daqp_driver.c")
    source += f"void qpik_daqp_layout(long* offsets) {{\n{report}}}\n"
    library = shared_library("qpik_daqp_layout", source)
    assert library is not None
    offsets = (ctypes.c_long * (len(fields) + 1))()
    ctypes.CDLL(str(library)).qpik_daqp_layout(offsets)
    assert list(offsets) == [getattr(daqp_native._Call, name).offset for name in fields] + [
        ctypes.sizeof(daqp_native._Call)
    ]
