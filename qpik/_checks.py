"""Input validation shared by the public API: each check names the argument it rejects."""

from __future__ import annotations

import functools
import math
import re
from typing import Any

import casadi as ca
import numpy as np

from qpik.compiled import CompiledFunction, dense_function
from qpik.exceptions import ConcurrentUseError, InvalidInputError

_NUMBERS = frozenset("iufO")  # numpy dtype kinds that may hold real numbers (O: checked below)


def float_array(value: Any, name: str) -> np.ndarray:
    """``value`` as a float64 array, raising if it is not real numbers: a string, a bool, a
    complex number (whose imaginary part a cast would drop) or a masked array (whose mask
    a cast would drop) is refused."""
    if isinstance(value, np.ma.MaskedArray):
        raise InvalidInputError(f"{name} is a masked array: fill it (np.ma.filled) before passing it")
    try:
        array = np.asarray(value)
        if array.dtype.kind not in _NUMBERS:
            raise TypeError(f"dtype {array.dtype}")
        return np.asarray(array, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be numeric (real numbers), got {value!r}") from exc


def finite_array(value: Any, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a float64 array, raising if it is non-numeric, misshapen or not finite."""
    array = float_array(value, name)
    if shape is not None and array.shape != shape:
        raise InvalidInputError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{name} contains NaN or inf: {array}")
    return array


def positive_limits(value: Any, name: str) -> np.ndarray:
    """A limit > 0, scalar or per joint; inf means no limit."""
    limit = float_array(value, name)
    if np.any(np.isnan(limit)) or np.any(limit <= 0):
        raise InvalidInputError(f"{name} must be > 0 (inf for no limit), got {value!r}")
    return limit


FLOAT64 = np.dtype(np.float64)


def owner_name(value: Any) -> str | None:
    """None, or a name that can be part of a C identifier (letters, digits and underscores,
    not starting with a digit): a task's or constraint's, as an export uses it."""
    if value is None:
        return None
    if not isinstance(value, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", value):
        raise InvalidInputError(
            f"name must be letters, digits and underscores (a C identifier), got {value!r}"
        )
    return value


def vector_fast(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """``value`` itself when it already is a float64 array of ``shape``, else a checked copy.

    The fast path does not look for NaN or inf: hot paths call it and then test one
    scalar that any NaN or inf would reach (a sum, a dot product) and call
    :func:`finite_array` only when that scalar is not finite.
    """
    if (
        type(value) is np.ndarray
        and value.shape == shape
        and (value.dtype is FLOAT64 or value.dtype == FLOAT64)
    ):
        return value  # (an unpickled array's float64 is equal to numpy's but not the same object)
    return finite_array(value, name, shape)


def joint_vector(value: Any, n: int, name: str = "q") -> np.ndarray:
    """A finite float64 vector of length ``n`` (joint positions, velocities, ...)."""
    return finite_array(value, name, (n,))


def finite_scalar(value: Any, name: str) -> float:
    """A finite float (not a bool, and not a string that reads as one)."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise InvalidInputError(f"{name} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(number):
        raise InvalidInputError(f"{name} must be finite, got {number}")
    return number


def positive(value: Any, name: str) -> float:
    """A finite float > 0 (time steps, lengths, gains)."""
    number = finite_scalar(value, name)
    if number <= 0.0:
        raise InvalidInputError(f"{name} must be > 0, got {number}")
    return number


def integer(value: Any, name: str, minimum: int = 0) -> int:
    """``value`` itself when it is an ``int`` of at least ``minimum`` (a bool is not one):
    counts, sizes, priorities."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        least = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
        raise InvalidInputError(f"{name} must be {least}, got {value!r}")
    return value


def non_negative(value: Any, name: str) -> float:
    """A finite float >= 0 (weights, margins, damping)."""
    number = finite_scalar(value, name)
    if number < 0.0:
        raise InvalidInputError(f"{name} must be >= 0, got {number}")
    return number


RIGID_TOL = 1e-6  # how far from a rotation (orthonormal, det +1) a transform's block may be


def rigidity_error(flat: ca.SX) -> ca.SX:
    """``‖RRᵀ-I‖² + ‖last row - e4‖² + [det R < 0]`` of ``T`` (row-major 16, SX): at most
    ``RIGID_TOL²`` for a rigid transform."""
    T = ca.reshape(flat, 4, 4).T
    R = T[:3, :3]
    return (
        ca.sumsqr(R @ R.T - ca.DM.eye(3))
        + ca.sumsqr(T[3, :] - ca.DM([[0, 0, 0, 1]]))
        + ca.if_else(ca.det(R) < 0, 1.0, 0.0)
    )


@functools.cache
def _transform_checker() -> CompiledFunction:
    """Compiled ``T (row-major 16) -> (rigidity_error(T), sum T)``."""
    flat = ca.SX.sym("T", 16)
    outputs = {"error": rigidity_error(flat), "sum": ca.sum1(flat)}
    return CompiledFunction(dense_function("qpik_rigid_check", [flat], outputs))


def rigid_transform(value: Any, name: str, tol: float = RIGID_TOL) -> np.ndarray:
    """A 4×4 homogeneous transform whose rotation block is orthonormal with det +1.

    ``set_target`` calls this every control step, so the test is one compiled call;
    only a failing matrix is examined in numpy, to say what is wrong with it.
    """
    T = vector_fast(value, (4, 4), name)
    checker = _transform_checker()
    checker.inputs[0][...] = T.reshape(-1)
    checker.trigger()
    if checker.outputs["error"].item() <= tol * tol and math.isfinite(checker.outputs["sum"].item()):
        return T
    finite_array(T, name)
    if not np.allclose(T[3], (0.0, 0.0, 0.0, 1.0), atol=tol):
        raise InvalidInputError(f"{name} must have last row [0, 0, 0, 1], got {T[3]}")
    raise InvalidInputError(
        f"{name} rotation block is not a rotation matrix (orthonormal, det +1):\n{T[:3, :3]}"
    )


def rigid_transforms(values: Any, name: str, count: int, tol: float = RIGID_TOL) -> np.ndarray:
    """``count`` 4×4 transforms at once (count, 4, 4), each checked as :func:`rigid_transform`
    does (one compiled call for all of them); the first bad one is named by its index."""
    T = np.asarray(values, dtype=float)
    if T.shape != (count, 4, 4):
        raise InvalidInputError(f"{name} must be {count} poses of 4×4, got shape {np.shape(values)}")
    checker = _transforms_checker(count)
    checker.inputs[0][...] = T.reshape(count, 16)
    checker.trigger()
    error, total = checker.outputs["error"].reshape(-1), checker.outputs["sum"].reshape(-1)
    bad = np.flatnonzero(~((error <= tol * tol) & np.isfinite(total)))
    if bad.size:
        rigid_transform(T[bad[0]], f"{name}[{bad[0]}]", tol)
    return T


@functools.cache
def _transforms_checker(count: int) -> CompiledFunction:
    """:func:`_transform_checker`'s function evaluated on ``count`` transforms per call."""
    return CompiledFunction(_transform_checker().function, repeat=count)


def take_turn(token: list[bool], what: str) -> None:
    """Take an object's one step token (``token.pop()`` is atomic, so two steps never
    overlap; the caller gives it back with ``token.append(True)`` when its step ends), or
    raise :class:`~qpik.ConcurrentUseError` at once when another thread holds it. ``what``
    names the object ("a controller", "an MPC")."""
    try:
        token.pop()
    except IndexError:
        kind = what.split()[-1]
        raise ConcurrentUseError(
            f"{kind}.step was called while another thread's step on this {kind} was running; "
            f"{what} steps for one thread at a time: give each thread its own, or hold a lock "
            "around step"
        ) from None
