r"""Denavit–Hartenberg tables: rows and their conversion to a chain.

Standard DH (Denavit & Hartenberg 1955, as in Spong) puts frame *i* at the far end
of link *i*:

.. math:: {}^{i-1}T_i = R_z(\theta_i)\,T_z(d_i)\,T_x(a_i)\,R_x(\alpha_i)

Modified DH (Craig 1986) puts it at the near end:

.. math:: {}^{i-1}T_i = R_x(\alpha_{i-1})\,T_x(a_{i-1})\,R_z(\theta_i)\,T_z(d_i)

In both, a revolute joint adds :math:`q_i` to :math:`\theta_i` and a prismatic joint
adds it to :math:`d_i`; the row's ``theta`` and ``d`` are the constant offsets. A
modified row *i* carries :math:`a_{i-1}, \alpha_{i-1}` in its ``a`` and ``alpha``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, Literal

import numpy as np

from qpik import spatial
from qpik._checks import finite_scalar
from qpik.chain import Fixed, Frame, Joint, JointKind, Move, Step
from qpik.exceptions import InvalidInputError

Convention = Literal["standard", "modified"]


@dataclass(frozen=True)
class DHRow:
    """One DH row: geometry (m, rad), joint type and limits.

    ``theta`` and ``d`` are offsets added to the joint variable of a revolute and a
    prismatic joint respectively. Limits bound the joint variable ``q`` itself.
    :meth:`qpik.Robot.from_dh` also takes a row as a mapping with these names, or as a
    tuple ``(a, alpha, d, theta[, joint[, q_min, q_max[, v_max[, a_max]]]])``.

    Attributes:
        a (float): the link length, m.
        alpha (float): the link twist, rad.
        d (float): the link offset, m (added to q for a prismatic joint).
        theta (float): the joint angle offset, rad (added to q for a revolute joint).
        joint (str): ``"revolute"`` or ``"prismatic"``.
        q_min (float): the lower limit of q, rad or m.
        q_max (float): the upper limit of q, rad or m.
        v_max (float): the velocity limit, rad/s or m/s (inf for none).
        a_max (float): the acceleration limit, rad/s² or m/s² (inf for none).
        name (str | None): the joint's name (default ``joint1``, ``joint2``, … in order).
    """

    a: float
    alpha: float
    d: float
    theta: float = 0.0
    joint: JointKind = "revolute"
    q_min: float = -math.pi
    q_max: float = math.pi
    v_max: float = math.inf
    a_max: float = math.inf
    name: str | None = None


_FIELDS = tuple(f.name for f in fields(DHRow))


def dh_row(row: DHRow | Mapping[str, Any] | Sequence[Any], index: int) -> DHRow:
    """Read one row given as a :class:`DHRow`, a mapping with its field names, or a tuple
    ``(a, alpha, d, theta[, joint[, q_min, q_max[, v_max[, a_max]]]])``; check every value."""
    where = f"DH row {index}"
    if isinstance(row, DHRow):
        values = {name: getattr(row, name) for name in _FIELDS}
    elif isinstance(row, Mapping):
        unknown = set(row) - set(_FIELDS)
        if unknown:
            raise InvalidInputError(f"{where}: unknown keys {sorted(unknown)}; allowed: {_FIELDS}")
        missing = {"a", "alpha", "d"} - set(row)
        if missing:
            raise InvalidInputError(f"{where}: missing keys {sorted(missing)}")
        values = dict(row)
    elif isinstance(row, Sequence) and not isinstance(row, str):
        if not 3 <= len(row) <= 9:
            raise InvalidInputError(
                f"{where}: expected (a, alpha, d, theta[, joint[, q_min, q_max[, v_max[, a_max]]]]), "
                f"got {len(row)} values"
            )
        values = dict(zip(_FIELDS, row, strict=False))
    else:
        raise InvalidInputError(f"{where}: expected a DHRow, a mapping or a tuple, got {row!r}")
    checked = DHRow(**values)
    for name in ("a", "alpha", "d", "theta"):
        finite_scalar(getattr(checked, name), f"{where} {name}")
    if checked.joint not in ("revolute", "prismatic"):
        raise InvalidInputError(f"{where}: joint must be 'revolute' or 'prismatic', got {checked.joint!r}")
    return checked


def dh_chain(
    rows: Iterable[Any],
    convention: Convention = "standard",
    tool: np.ndarray | None = None,
    base: np.ndarray | None = None,
) -> tuple[list[Joint], list[Step], tuple[DHRow, ...]]:
    """Joints and chain steps of a DH table; frames ``base``, ``link1``…``linkN``, ``tool``."""
    if convention not in ("standard", "modified"):
        raise InvalidInputError(f"convention must be 'standard' or 'modified', got {convention!r}")
    table = tuple(dh_row(row, i + 1) for i, row in enumerate(rows))
    if not table:
        raise InvalidInputError("a DH table needs at least one row")
    steps: list[Step] = []
    if base is not None:
        steps.append(Fixed(base))
    steps.append(Frame("base"))
    joints: list[Joint] = []
    for i, row in enumerate(table):
        revolute = row.joint == "revolute"
        joints.append(
            Joint(
                name=row.name or f"joint{i + 1}",
                kind=row.joint,
                offset=row.theta if revolute else row.d,
                q_min=row.q_min,
                q_max=row.q_max,
                v_max=row.v_max,
                a_max=row.a_max,
            )
        )
        # the joint's own constant (d for revolute, theta for prismatic) commutes with its motion
        constant = (
            spatial.translation([0.0, 0.0, row.d])
            if revolute
            else spatial.transform(spatial.rot_z(row.theta))
        )
        link = spatial.translation([row.a, 0.0, 0.0]) @ spatial.transform(spatial.rot_x(row.alpha))
        if convention == "standard":
            steps += [Move(i), Fixed(constant @ link)]
        else:
            steps += [Fixed(link @ constant), Move(i)]
        steps.append(Frame(f"link{i + 1}"))
    steps += [Fixed(np.eye(4) if tool is None else tool), Frame("tool")]
    return joints, steps, table
