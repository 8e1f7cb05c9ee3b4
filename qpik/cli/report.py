"""The text the ``qpik`` command prints about robots: ``qpik robots`` (:func:`robots_table`)
and ``qpik info`` (:func:`report`)."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable

import numpy as np

import qpik


def numbers(values: Iterable[float], digits: int) -> str:
    """``[180.0 0.0 -45.0]``: fixed-point numbers with ``digits`` decimals, a rounding's
    negative zero shown as 0 (where numpy's printing switches to ``1.8e+02 9.9e-16``)."""
    shown = [f"{value:.{digits}f}" for value in values]
    return (
        "["
        + " ".join(text[1:] if text.startswith("-") and float(text) == 0.0 else text for text in shown)
        + "]"
    )


def robots_table() -> str:
    """The built-in robots, one line each: joints, their kinds, the tip, the limits known."""
    lines = [f"  {'name':<16}{'joints':>6}  {'kinds':<9}{'tip':<7}{'v_max (rad/s)':<15}a_max"]
    arms = [*qpik.robots.BUILTIN.items(), ("planar_chain:N", lambda: qpik.robots.planar_chain(5))]
    for name, make in arms:
        robot = make()
        chain = name.endswith(":N")
        kinds = "R × N" if chain else "".join("R" if j.kind == "revolute" else "P" for j in robot.joints)
        speeds = f"{robot.v_max.min():.2f}–{robot.v_max.max():.2f}"
        accelerations = (
            "none (pass a_max)"
            if np.any(np.isinf(robot.a_max))
            else f"{robot.a_max.min():g}–{robot.a_max.max():g}"
        )
        lines.append(
            f"  {name:<16}{'N' if chain else robot.n:>6}  {kinds:<9}{robot.tip:<7}{speeds:<15}{accelerations}"
        )
    return "\n".join(lines)


def report(robot: qpik.Robot, q: np.ndarray | None = None, table: bool = True) -> str:
    """A plain-text report: DH table, limits, the tip pose at ``q`` (default neutral),
    manipulability and the directions the arm cannot move in."""
    q = robot.q_neutral if q is None else q
    lines = [f"{robot.name}: {robot.n} joints, frames {', '.join(robot.frame_names)}"]
    if table and robot.dh is not None:
        lines += [
            f"{robot.convention} DH table (m, deg) and limits (deg, deg/s):",
            f"  {'joint':<8}{'a':>9}{'alpha':>8}{'d':>9}{'theta':>8}  {'q_min':>7}{'q_max':>7}{'v_max':>7}",
        ]
        for joint, row in zip(robot.joints, robot.dh, strict=True):
            lines.append(
                f"  {joint.name:<8}{row.a:>9.4f}{math.degrees(row.alpha):>8.1f}{row.d:>9.4f}"
                f"{math.degrees(row.theta):>8.1f}  {math.degrees(row.q_min):>7.1f}"
                f"{math.degrees(row.q_max):>7.1f}{math.degrees(row.v_max):>7.1f}"
            )
    elif table:
        width = max(16, *(len(joint.name) + 1 for joint in robot.joints))
        lines.append("  joint limits (deg, deg/s; m, m/s for a prismatic joint):")
        lines.append(f"  {'joint':<{width}}{'q_min':>9}{'q_max':>9}{'v_max':>9}")
        for joint in robot.joints:
            scale = math.degrees(1.0) if joint.kind == "revolute" else 1.0
            low, high, speed = (scale * value for value in (joint.q_min, joint.q_max, joint.v_max))
            lines.append(f"  {joint.name:<{width}}{low:>9.1f}{high:>9.1f}{speed:>9.1f}")
    T, J = robot.fk_jacobian(q)
    rpy = np.degrees(qpik.spatial.matrix_to_rpy(T[:3, :3]))
    lines += [
        f"at q = {numbers(q, 3)} rad:",
        f"  {robot.tip} position {numbers(T[:3, 3], 4)} m, rpy {numbers(rpy, 1)} deg",
    ]
    names = ("vx", "vy", "vz", "wx", "wy", "wz")
    moving = list(robot.twist_rows())
    if len(moving) < 6:
        lines.append(
            f"  the tip moves along {', '.join(names[i] for i in moving)} only; measures on those rows"
        )
    for rows, label in ((moving, "twist"), ([i for i in moving if i < 3], "position")):
        if 0 < len(rows) <= robot.n:  # more rows than joints: Yoshikawa's measure is 0 by definition
            lines.append(f"  manipulability (yoshikawa, {label}): {qpik.manipulability(J[rows]):.4g}")
    for kind in ("inverse_condition", "min_singular_value"):
        lines.append(f"  manipulability ({kind}): {qpik.manipulability(J[moving], kind):.4g}")
    directions = qpik.singular_directions(J[moving], tol=1e-6)
    if directions.shape[1] == 0:
        lines.append("  no singular direction: the tip can move along every one of those directions")
    for k in range(directions.shape[1]):
        axis = " ".join(f"{value:+.3f}{names[i]}" for value, i in zip(directions[:, k], moving, strict=True))
        lines.append(f"  cannot move along {axis}")
    return "\n".join(lines + _geometry_lines(robot))


def _geometry_lines(robot: qpik.Robot) -> list[str]:
    """The collision model in a line (shapes by kind), and the links left without theirs."""
    kinds = Counter(type(item.shape).__name__ for item in robot.geometry)
    summary = ", ".join(f"{kind} × {count}" for kind, count in kinds.items())
    lines = [f"collision model: {len(robot.geometry)} shapes ({summary or 'none'})"]
    if robot.missing_geometry:
        lines.append(f"  links without their meshes (not loaded): {', '.join(robot.missing_geometry)}")
    return lines
