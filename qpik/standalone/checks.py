"""What an exported library checks of a value written to a parameter, and which
parameters are targets a step needs first, read from the Python classes that own them.

Python refuses a bad value where it is written: a weight through ``Task.weight`` (finite,
every value >= 0), a gain through :class:`~qpik.parameters.GainParameter` (>= 0, or
``None`` stored as -1), any other :class:`~qpik.parameters.ScalarParameter` through its
own check (:func:`~qpik._checks.non_negative`, :func:`~qpik._checks.positive`), a pose
through :func:`~qpik._checks.rigid_transform` (``set_target``, ``Obstacle.set_pose``).
:func:`kind` names the same rule for each parameter, and ``native/checks.c`` applies it
in ``NAME_set_parameter`` (and so in every typed setter), which then writes nothing. A
parameter none of these guards is checked finite, as ``Parametrized.set_parameter`` does.

A task whose ``ready`` can be False (:class:`~qpik.tasks.pose_task.PoseTask` until
``set_target``, :class:`~qpik.tasks.DriftCorrectionTask` until ``set_reference``) makes
``Controller.step`` raise :class:`~qpik.InvalidInputError` until it has a target;
:func:`target_of` names the parameter whose write gives it one in the library.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from qpik._checks import RIGID_TOL, non_negative, positive
from qpik.collision.obstacle import Obstacle
from qpik.exceptions import ExportError
from qpik.parameters import GainParameter, Parametrized, ScalarParameter
from qpik.tasks.base import Task
from qpik.tasks.drift_correction_task import DriftCorrectionTask
from qpik.tasks.pose_task import PoseTask

FINITE, NON_NEGATIVE, POSITIVE, GAIN, RIGID, FIXED = range(6)
"""The rules, numbered as ``native/checks.c`` numbers them."""

RULES = {
    FINITE: "finite",
    NON_NEGATIVE: "each >= 0",
    POSITIVE: "> 0",
    GAIN: ">= 0, or -1 for None (1/dt)",
    RIGID: f"a rigid transform (rotation orthonormal, det +1; last row 0 0 0 1; to {RIGID_TOL:g})",
    FIXED: "fixed: only the value it has (Python has no setter for it)",
}
"""What the header says of each rule."""

_WRITTEN_BY_METHODS = (  # checks made by a method or property, not by a parameter descriptor
    (PoseTask, "target", RIGID),  # set_target: rigid_transform
    (Obstacle, "pose", RIGID),  # set_pose: rigid_transform
    (Task, "weight", NON_NEGATIVE),  # the weight property: _weights
    (DriftCorrectionTask, "gain", FIXED),  # a read-only property: always None (1/dt)
)
_SCALAR_CHECKS: dict[Callable[[Any, str], float], int] = {non_negative: NON_NEGATIVE, positive: POSITIVE}
_TARGETS = ((PoseTask, "target"), (DriftCorrectionTask, "reference"))


def kind(owner: Parametrized, name: str) -> int:
    """The rule Python applies to a value written to ``owner``'s parameter ``name``.

    Raises:
        ExportError: the parameter is a :class:`~qpik.parameters.ScalarParameter` with a
            check of its own, which the library cannot apply.
    """
    for owner_class, parameter, rule in _WRITTEN_BY_METHODS:
        if isinstance(owner, owner_class) and name == parameter:
            return rule
    attribute = getattr(type(owner), name, None)
    if isinstance(attribute, GainParameter):
        return GAIN
    if isinstance(attribute, ScalarParameter):
        checked = _SCALAR_CHECKS.get(attribute.validated)
        if checked is None:
            raise ExportError(
                f"{type(owner).__name__}.{name} has a check of its own that the library cannot apply"
            )
        return checked
    return FINITE


def target_of(owner: Parametrized) -> str | None:
    """The parameter whose write gives a task its target, for a task that can be without
    one (its class says when it is ``ready``); None for anything else.

    Raises:
        ExportError: a task says when it is ready, but not through a target the export knows.
    """
    if not isinstance(owner, Task) or type(owner).ready is Task.ready:
        return None
    for task_class, name in _TARGETS:
        if isinstance(owner, task_class):
            return name
    raise ExportError(
        f"{owner!r} says when it is ready (Task.ready), but the export cannot tell which of its "
        "parameters is the target a step needs"
    )
