"""An exported controller driven through ctypes, as the export tests step it."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

import qpik
from qpik.standalone import owner_names

_DOUBLES = ctypes.POINTER(ctypes.c_double)


class Exported:
    """One workspace of an exported library, stepped as a controller is."""

    def __init__(self, library: Path, name: str, controller: qpik.Controller) -> None:
        self._lib = lib = ctypes.CDLL(str(library))
        self._name = name
        getattr(lib, f"{name}_workspace_size").restype = ctypes.c_size_t
        self._step = getattr(lib, f"{name}_step")
        self._step.argtypes = [ctypes.c_void_p, _DOUBLES, ctypes.c_double, _DOUBLES]
        self._set = getattr(lib, f"{name}_set_parameter")
        self._set.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_char_p, _DOUBLES, ctypes.c_int]
        self.workspace = ctypes.create_string_buffer(getattr(lib, f"{name}_workspace_size")())
        assert getattr(lib, f"{name}_init")(self.workspace) == 0
        self._names = owner_names(controller)
        self.qd = np.zeros(controller.robot.n)

    def copy_parameters(self, owner: qpik.tasks.Task | qpik.constraints.Constraint) -> None:
        """Set every parameter of ``owner`` to its value in Python."""
        for parameter, view in owner.parameters.items():
            value = np.ascontiguousarray(view, dtype=np.float64).reshape(-1)
            status = self._set(
                self.workspace,
                self._names[id(owner)].encode(),
                parameter.encode(),
                value.ctypes.data_as(_DOUBLES),
                value.size,
            )
            assert status == 0, (owner, parameter, status)

    def step(self, q: np.ndarray, dt: float) -> int:
        """A step's status; the command in ``qd``."""
        q = np.ascontiguousarray(q, dtype=np.float64)
        return int(
            self._step(self.workspace, q.ctypes.data_as(_DOUBLES), dt, self.qd.ctypes.data_as(_DOUBLES))
        )

    def release(self) -> None:
        getattr(self._lib, f"{self._name}_release")(self.workspace)
