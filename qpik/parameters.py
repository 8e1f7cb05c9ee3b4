"""Named numeric parameters owned by a task or constraint, read by compiled problems in place.

Every task and constraint keeps its targets, weights and gains in ONE flat float64
array of its own; each named parameter is a view of a slice of it. A compiled
problem binds that array as one of its inputs (one input per owner), so writing a
parameter in place (``set_target``, ``task.weight = ...``) reaches every problem
that uses the owner at once, and a step copies nothing. That is what lets one task
serve several controllers (and an MPC) at the same time.

Declare parameters in ``__init__`` with :meth:`Parametrized.parameter`; read their
symbols while building with ``ctx.params[name]``. Once a problem has bound the
owner, its layout is fixed: declaring a new parameter then raises.

Pickling and copying (``pickle``, ``copy.deepcopy``) keep an owner's parameters and
attributes, with every attribute that is a view of the parameter array again a view of
the copy's own array, and leave out its per-robot caches of compiled functions (weak
dictionaries), which the copy builds again when it needs them. The copy is bound to no
problem.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any

import casadi as ca
import numpy as np

from qpik._checks import finite_array, non_negative
from qpik.exceptions import InvalidInputError


class Parametrized:
    """Base of everything that owns problem parameters (tasks, constraints).

    Its parameters are live: a write reaches every compiled problem at its next step.
    The public attributes a subclass lists in ``fixed_after_build`` are read when a
    problem is built (a frame's name, a limit baked into the rows): once one is, writing
    them raises :class:`~qpik.InvalidInputError` saying how to change them, and so does
    writing a public attribute the object does not have (a constructor's argument kept
    under another name, a typo), so that no setting is silently ignored."""

    fixed_after_build: tuple[str, ...] = ()
    advancing = False  # whether advance() has work at the next step (kept current by an owner)

    def __init__(self) -> None:
        self._values = np.zeros(0)  # the flat array compiled problems read
        self._slices: dict[str, slice] = {}
        self._views: dict[str, np.ndarray] = {}
        self._bound = False

    def __setattr__(self, name: str, value: Any) -> None:
        if self.__dict__.get("_bound", False):
            kind = type(self).__name__
            if name in type(self).fixed_after_build:
                raise InvalidInputError(
                    f"{kind}.{name} is read when a controller or MPC is built, and this {kind} is "
                    f"in one: make a new one with the {name} you want and build again (weights, "
                    "gains, targets and other parameters are live)"
                )
            if not name.startswith("_") and not hasattr(self, name):
                # a constructor's argument that is no attribute (on_infeasible), or a typo:
                # nothing would read it
                raise InvalidInputError(
                    f"{kind} has no attribute {name!r} to set: nothing in a built controller or "
                    f"MPC would read it (a constructor argument is given when making a {kind})"
                )
        super().__setattr__(name, value)

    def parameter(self, name: str, value: Any) -> np.ndarray:
        """Declare the parameter ``name`` with its initial ``value`` (a number or an array of
        any shape, stored flat) and return its live 1-D view. Write it in place, or with
        :meth:`set_parameter`; the value reaches every compiled problem using this object."""
        if not isinstance(name, str) or not name.isidentifier():
            raise InvalidInputError(f"a parameter name must be an identifier, got {name!r}")
        if "_slices" not in self.__dict__:
            raise InvalidInputError(
                f"{type(self).__name__}: call super().__init__(...) before self.parameter({name!r}, ...)"
            )
        if name in self._slices:
            reserved = name in ("weight", "gain", "lm_damping")
            base = "; the Task base class declares weight, gain and lm_damping" if reserved else ""
            raise InvalidInputError(
                f"{type(self).__name__} already has a parameter {name!r} (declared: "
                f"{', '.join(self._slices)}{base}): choose another name"
            )
        if self._bound:
            raise InvalidInputError(
                f"{type(self).__name__} is already used by a compiled problem: declare {name!r} in __init__"
            )
        flat = finite_array(value, name).reshape(-1)
        start = self._values.size
        self._values = np.concatenate((self._values, flat))
        self._slices[name] = slice(start, start + flat.size)
        self._views = {key: self._values[s] for key, s in self._slices.items()}
        return self._views[name]

    def set_parameter(self, name: str, value: Any) -> None:
        """Write ``value`` (same number of entries as declared, finite) into parameter ``name``."""
        view = self._view(name)
        array = finite_array(value, name).reshape(-1)
        if array.size != view.size:
            raise InvalidInputError(f"{name} needs {view.size} values, got {array.size}")
        view[...] = array

    @property
    def parameters(self) -> Mapping[str, np.ndarray]:
        """Name → live 1-D view of each declared parameter (read-only mapping; a name it
        does not hold is a KeyError saying the names it does)."""
        return _ParameterViews(self)

    def _view(self, name: str) -> np.ndarray:
        try:
            return self._views[name]
        except KeyError:
            raise InvalidInputError(_unknown(type(self).__name__, name, self._views)) from None

    def parameter_symbols(self, prefix: str = "p") -> tuple[ca.SX, ParameterSymbols]:
        """A fresh SX symbol of the flat array and its named slices, for building."""
        symbol = ca.SX.sym(prefix, self._values.size)
        return symbol, ParameterSymbols(self, {name: symbol[s] for name, s in self._slices.items()})

    @property
    def parameter_count(self) -> int:
        """How many numbers the flat parameter array holds."""
        return int(self._values.size)

    def advance(self, dt: float, reader: Any = None) -> None:
        """Called at the start of each step of ``dt`` s by a controller or MPC using this
        owner while :attr:`advancing` is true (default: nothing): state the parameters
        follow from step to step (an obstacle's estimated twist). ``reader`` is the
        caller's step hooks, one per controller or MPC, for state kept per reader."""

    def parts(self) -> tuple[Parametrized, ...]:
        """Other parameter owners this one builds with (a collision constraint's obstacles):
        a compiled problem binds their arrays too, and ``ctx.params_of(part)`` gives their
        symbols. Default: none."""
        return ()

    def bind(self) -> np.ndarray:
        """The flat array for a compiled input; from now on the layout is fixed."""
        self._bound = True
        return self._values

    def __getstate__(self) -> dict[str, Any]:
        """The attributes, with views of the parameter array as ``_View`` (offset, shape,
        strides) and weak per-robot caches as ``_Fresh``: see the module docstring."""
        values = self._values
        start = values.__array_interface__["data"][0]
        state: dict[str, Any] = {}
        for name, value in self.__dict__.items():
            if name == "_views":  # rebuilt from the slices
                continue
            if isinstance(value, (weakref.WeakKeyDictionary, weakref.WeakValueDictionary)):
                state[name] = _Fresh(type(value))
            elif isinstance(value, np.ndarray) and value is not values and value.base is values:
                offset = value.__array_interface__["data"][0] - start
                state[name] = _View(offset, value.shape, value.strides)
            else:
                state[name] = value
        state["_bound"] = False
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        values = state["_values"]
        for name, value in state.items():
            if isinstance(value, _Fresh):
                value = value.kind()
            elif isinstance(value, _View):
                value = value.of(values)
            self.__dict__[name] = value
        self._views = {key: values[s] for key, s in self._slices.items()}


class _View:
    """A view of an owner's parameter array, as pickled: where it starts (bytes), its shape
    and strides."""

    def __init__(self, offset: int, shape: tuple[int, ...], strides: tuple[int, ...]) -> None:
        self.offset, self.shape, self.strides = offset, shape, strides

    def of(self, values: np.ndarray) -> np.ndarray:
        return np.ndarray(self.shape, np.float64, values, self.offset, self.strides)


class _Fresh:
    """A cache that a copy starts empty: its type."""

    def __init__(self, kind: type) -> None:
        self.kind = kind


RENAMED = {"lm": "lm_damping", "influence": "influence_distance"}
"""Parameter names of earlier qpik versions → their names now (their attributes' names):
asking for an old one says what it is called."""


def _unknown(owner: str, name: str, known: Iterable[str]) -> str:
    """What to say when ``owner`` is asked for a parameter ``name`` it does not have."""
    known = list(known)
    if RENAMED.get(name) in known:
        return f"{owner} has no parameter {name!r}: it is called {RENAMED[name]!r}, as its attribute"
    return f"{owner} has no parameter {name!r}; it has {', '.join(known) or 'none'}"


class _ParameterViews(Mapping[str, np.ndarray]):
    """:attr:`Parametrized.parameters`: the owner's live views by name, read-only."""

    __slots__ = ("_owner",)

    def __init__(self, owner: Parametrized) -> None:
        self._owner = owner

    def __getitem__(self, name: str) -> np.ndarray:
        views = self._owner._views
        try:
            return views[name]
        except KeyError:
            raise KeyError(_unknown(type(self._owner).__name__, name, views)) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._owner._views)

    def __len__(self) -> int:
        return len(self._owner._views)


class ScalarParameter:
    """A public attribute stored as the one-value parameter of the same name, checked on
    every write.

    ``lm_damping = ScalarParameter()`` on a :class:`Parametrized` class reads and writes
    ``self.parameters["lm_damping"]``; the owner declares the parameter in ``__init__``.
    """

    def __init__(self, check: Callable[[Any, str], float] = non_negative) -> None:
        self.validated = check  # the value to store, or InvalidInputError naming the attribute
        self.name = ""  # the attribute's, given by __set_name__

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Parametrized | None, owner: type) -> Any:
        if obj is None:
            return self
        return float(obj._view(self.name)[0])

    def __set__(self, obj: Parametrized, value: Any) -> None:
        obj._view(self.name)[0] = self.validated(value, self.name)


class GainParameter(ScalarParameter):
    """A gain in 1/s where ``None`` means 1/dt (stored as -1)."""

    def __init__(self) -> None:
        super().__init__(lambda value, name: -1.0 if value is None else non_negative(value, name))

    def __get__(self, obj: Parametrized | None, owner: type) -> Any:
        value = super().__get__(obj, owner)
        return value if obj is None or value >= 0 else None


def gain_symbol(gain: ca.SX, dt: ca.SX) -> ca.SX:
    """The gain parameter's value, where a negative value stands for ``None`` (= 1/dt)."""
    return ca.if_else(gain < 0, 1.0 / dt, gain)


class ParameterSymbols(dict[str, ca.SX]):
    """An owner's parameter symbols by name (``ctx.params``); asking for one it never
    declared names the owner and what it has."""

    def __init__(self, owner: Parametrized, symbols: dict[str, ca.SX]) -> None:
        super().__init__(symbols)
        self.owner = owner

    def __missing__(self, name: str) -> ca.SX:
        if RENAMED.get(name) in self:
            raise InvalidInputError(_unknown(repr(self.owner), name, self))
        raise InvalidInputError(
            f"{self.owner!r} has no parameter {name!r} (it has {sorted(self) or 'none'}); "
            f"declare it in __init__ with self.parameter({name!r}, value)"
        )
