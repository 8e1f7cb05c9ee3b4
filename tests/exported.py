"""An exported controller driven through ctypes, as the export tests step it."""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import numpy as np

import qpik
from qpik.parameters import Parametrized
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

    def write(self, owner: str, parameter: str, value: Any) -> int:
        """``NAME_set_parameter``'s status for ``value`` (flattened) written to ``owner``'s
        ``parameter`` (``owner`` by its name in the library)."""
        flat = np.ascontiguousarray(value, dtype=np.float64).reshape(-1)
        pointer = flat.ctypes.data_as(_DOUBLES)
        return int(self._set(self.workspace, owner.encode(), parameter.encode(), pointer, flat.size))

    def write_typed(self, owner: str, parameter: str, value: Any) -> int:
        """The status of the typed setter ``NAME_set_<owner>_<parameter>``."""
        setter = getattr(self._lib, f"{self._name}_set_{owner}_{parameter}")
        setter.argtypes = [ctypes.c_void_p, _DOUBLES]
        flat = np.ascontiguousarray(value, dtype=np.float64).reshape(-1)
        return int(setter(self.workspace, flat.ctypes.data_as(_DOUBLES)))

    def name_of(self, owner: Parametrized) -> str:
        """What the library calls ``owner``."""
        return self._names[id(owner)]

    def copy_parameters(self, owner: Parametrized) -> None:
        """Set every parameter of ``owner`` to its value in Python."""
        for parameter, view in owner.parameters.items():
            status = self.write(self.name_of(owner), parameter, view)
            assert status == 0, (owner, parameter, status)

    def step(self, q: np.ndarray, dt: float) -> int:
        """A step's status; the command in ``qd``."""
        q = np.ascontiguousarray(q, dtype=np.float64)
        return int(
            self._step(self.workspace, q.ctypes.data_as(_DOUBLES), dt, self.qd.ctypes.data_as(_DOUBLES))
        )

    def step_alike(self, reference: qpik.Controller, q: np.ndarray, dt: float, what: str = "") -> np.ndarray:
        """A step of the library and of ``reference`` at ``q``: the library's status OK and
        its command the controller's to 1e-12. Returns the next q."""
        assert self.step(q, dt) == 0, what
        qd = reference.step(q, dt)
        np.testing.assert_allclose(self.qd, qd, rtol=0.0, atol=1e-12, err_msg=what)
        return reference.robot.integrate(q, qd, dt)

    def release(self) -> None:
        getattr(self._lib, f"{self._name}_release")(self.workspace)
