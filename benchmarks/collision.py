"""Microseconds per control step with collision avoidance: qpik against mink and pink.

    python benchmarks/collision.py [--scene panda|ur10|all] [--steps N] [--block K]

Two scenes (``--scene all``, the default, prints both tables). Everywhere: a frame task
(position cost 1, orientation cost 0.5), a posture task (cost 1e-3), joint position and
velocity limits, dt = 10 ms, the tip following a vertical circle that runs through a
box; collision avoidance with min distance 10 mm, influence 50 mm, gain 20/s; qpik gets
the weights cost².

**Panda** (qpik's built-in capsule model, the flange on a circle of radius 0.15 m, one
lap in 6.3 s). Rows:

(a) qpik+daqp without collision avoidance;
(b) qpik+daqp with ``CollisionAvoidance([box], self_collision=True)``: every pair of
    qpik's Panda capsules and the box that :func:`qpik.collision.collision_pairs` watches;
(c) mink with ``CollisionAvoidanceLimit`` on the same geometry (``robot.to_mjcf()`` plus
    the box) and the same pairs, min distance 10 mm, detection distance 50 mm: once with
    its default gain 0.85 (applied to Δq = q̇Δt, so its bound on q̇ is 1/Δt looser than
    the gain says) and once with the gain that makes its bound qpik's (20/s · Δt² =
    0.002);
(d) pink with ``SelfCollisionBarrier`` on the same capsules (hpp-fcl) and the box
    as a geometry fixed to the world, d_min 10 mm.

Closest distances are qpik's closed-form ones, on each library's own joint vector.

**UR10** (``ur10_robot.urdf`` of ``example-robot-data``, tip ``tool0``, its seven convex
collision meshes; from the elbow-up home pose, tool down, ``tool0`` on a circle of radius
0.25 m, one lap in 6.3 s, through a box of 0.5 × 0.1 × 0.1 m). Rows:

(a) qpik+daqp without collision avoidance;
(b) qpik+daqp with ``CollisionAvoidance([box], self_collision=True)`` on the meshes
    (their convex hulls) and the pairs qpik watches;
(c) the same on ``robot.with_capsules()`` (one bounding capsule per link mesh), with the
    pairs qpik watches on that model ("n/a" where this qpik has no ``with_capsules``);
(d) mink with ``CollisionAvoidanceLimit`` on the same meshes, loaded into MuJoCo from
    the same URDF (a copy with absolute STL paths, no visuals, static bodies kept), on
    (b)'s pairs, with gains 0.85 and 0.002 as on the Panda. mink leaves out the pairs
    of geoms welded together or on parent and child bodies, which here includes every
    pair of a link fixed to the world (the base, and the shoulder's parent) with the box
    fixed to the world: the table says how many it kept.

Closest distances are judged by a referee that shares no code with qpik: Pinocchio's
kinematics from the URDF and coal's signed GJK/EPA distances on the convex hulls of the
same STL files (coal's own qhull), over (b)'s pairs, for every row, on each library's own
joint vector. The tracking error is the tool position's distance from the target.

The libraries run interleaved, one step each in turn (``--block`` steps with
``--block``); each row gives the median and p99 of the per-step wall time (solve and
integrate) and their ratios to rows (b) and (a). Distances and errors are computed after
the run, not between the timed steps.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import qpik
from qpik import constraints as qc
from qpik.collision import Box, Capsule, Obstacle, Pair, PairDistances, Sphere

DT = 0.01
MIN_DISTANCE, INFLUENCE, GAIN = 0.01, 0.05, 20.0
MINK_GAINS = (0.85, GAIN * DT**2)  # mink's default, and the one that makes its bound qpik's
BOX = (np.array([0.55, 0.0, 0.45]), np.array([0.1, 0.4, 0.1]))  # Panda: centre, size (m)
POSITION_COST, ORIENTATION_COST, POSTURE_COST = 1.0, 0.5, 1e-3

UR10_URDF = "ur_description/urdf/ur10_robot.urdf"  # under example-robot-data's robots/
UR10_PACKAGE = "example-robot-data"
UR10_HOME = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])  # elbow up, tool down
UR10_RADIUS, UR10_SHIFT = 0.25, np.array([0.1, 0.0, 0.0])
UR10_BOX_SIZE = np.array([0.1, 0.5, 0.1])  # across the circle's plane (m)
UR10_BOX_AT = 0.75 * np.pi  # the circle's angle at the box's centre

Target = Callable[[int], np.ndarray]  # step -> target pose (4×4)
Stepper = Callable[[int], tuple[float, np.ndarray]]  # step -> (seconds, joint vector after it)


def circle(T0: np.ndarray, radius: float, shift: np.ndarray) -> Target:
    """``T0`` moved along a vertical circle in its xz plane, one radian per second,
    starting at ``T0`` + ``shift``."""

    def target(k: int) -> np.ndarray:
        T = T0.copy()
        w = DT * k
        T[:3, 3] += radius * np.array([np.sin(w), 0.0, np.cos(w) - 1.0]) + shift
        return T

    return target


def qpik_stepper(robot: qpik.Robot, box: Obstacle | None, target: Target, q0: np.ndarray) -> Stepper:
    track = qpik.tasks.FrameTask(
        robot.tip,
        position_weight=POSITION_COST**2,
        orientation_weight=ORIENTATION_COST**2,
        lm_damping=0.0,
    )
    posture = qpik.tasks.PostureTask(q0, weight=POSTURE_COST**2)
    limits: list[qc.Constraint] = [qc.JointPositionLimits(), qc.JointVelocityLimits()]
    if box is not None:
        limits.append(qc.CollisionAvoidance([box], True, MIN_DISTANCE, INFLUENCE, GAIN))
    controller = qpik.Controller(robot, [track, posture], limits)
    q = q0.copy()

    def step(k: int) -> tuple[float, np.ndarray]:
        nonlocal q
        track.set_target(target(k))
        start = time.perf_counter()
        q = robot.integrate(q, controller.step(q, DT), DT)
        return time.perf_counter() - start, q

    return step


def mink_stepper(
    model: Any,
    frame: tuple[str, str],
    q0: np.ndarray,
    geom_pairs: Sequence[tuple[Sequence[int | str], Sequence[int | str]]],
    velocities: dict[str, float],
    gain: float,
    target: Target,
) -> tuple[Stepper, set[tuple[int, int]]]:
    """mink on a MuJoCo model; ``frame`` is the tracked (name, "site" | "body"). Returns
    the stepper and the geom id pairs (low, high) mink kept of ``geom_pairs``."""
    import mink

    configuration = mink.Configuration(model, q0.copy())
    track = mink.FrameTask(*frame, position_cost=POSITION_COST, orientation_cost=ORIENTATION_COST)
    posture = mink.PostureTask(model, cost=POSTURE_COST)
    posture.set_target(q0.copy())
    avoid = mink.CollisionAvoidanceLimit(
        model,
        geom_pairs=geom_pairs,
        gain=gain,
        minimum_distance_from_collisions=MIN_DISTANCE,
        collision_detection_distance=INFLUENCE,
    )
    limits = [mink.ConfigurationLimit(model, gain=1.0), mink.VelocityLimit(model, velocities), avoid]

    def step(k: int) -> tuple[float, np.ndarray]:
        track.set_target(mink.SE3.from_matrix(target(k)))
        start = time.perf_counter()
        v = mink.solve_ik(configuration, [track, posture], DT, solver="daqp", limits=limits)
        configuration.integrate_inplace(v, DT)
        return time.perf_counter() - start, configuration.q.copy()

    return step, {(int(a), int(b)) for a, b in avoid.geom_id_pairs}


def pink_stepper(robot: qpik.Robot, pairs: list[Pair], target: Target) -> Stepper | str:
    try:
        import hppfcl
        import pink
        import pinocchio as pin
        from pink.barriers import SelfCollisionBarrier
    except ImportError as exc:
        return f"not run: {exc}"
    model = pin.buildModelFromXML(robot.to_urdf())
    geometry = pin.GeometryModel()
    for item in robot.geometry:
        frame = model.frames[model.getFrameId(item.frame)]
        shape = item.shape
        placement = frame.placement * pin.SE3(item.offset)
        if isinstance(shape, Capsule):
            fcl = hppfcl.Capsule(shape.radius, shape.length)
        elif isinstance(shape, Sphere):
            fcl = hppfcl.Sphere(shape.radius)
        else:
            raise TypeError(f"pink's model here takes capsules and spheres, not {shape!r}")
        geometry.addGeometryObject(pin.GeometryObject(item.name, frame.parentJoint, placement, fcl))
    centre, size = BOX
    geometry.addGeometryObject(pin.GeometryObject("box", 0, pin.SE3(np.eye(3), centre), hppfcl.Box(*size)))
    ids = {o.name: i for i, o in enumerate(geometry.geometryObjects)}
    for p in pairs:
        geometry.addCollisionPair(pin.CollisionPair(ids[p.a.name], ids[p.b.name]))
    configuration = pink.Configuration(
        model, model.createData(), robot.q_neutral.copy(), collision_model=geometry
    )
    track = pink.tasks.FrameTask(robot.tip, position_cost=POSITION_COST, orientation_cost=ORIENTATION_COST)
    posture = pink.tasks.PostureTask(cost=POSTURE_COST)
    posture.set_target(robot.q_neutral.copy())
    limits = [pink.limits.ConfigurationLimit(model, config_limit_gain=1.0), pink.limits.VelocityLimit(model)]
    barrier = SelfCollisionBarrier(n_collision_pairs=len(pairs), gain=1.0, d_min=MIN_DISTANCE)

    def step(k: int) -> tuple[float, np.ndarray]:
        track.set_target(pin.SE3(target(k)))
        start = time.perf_counter()
        v = pink.solve_ik(
            configuration, [track, posture], DT, solver="daqp", limits=limits, barriers=[barrier]
        )
        configuration.integrate_inplace(v, DT)
        return time.perf_counter() - start, configuration.q.copy()

    return step


# -- running and reporting ----------------------------------------------------------------------


@dataclass
class Row:
    """One library's run: its stepper (None: not run, shown as n/a) and what it recorded."""

    stepper: Stepper | None
    limit: int | None = None  # at most this many steps
    order: np.ndarray | None = None  # the robot's joints in the library's joint vector, if not 0…n-1
    times: list[float] = field(default_factory=list)
    visited: list[tuple[int, np.ndarray]] = field(default_factory=list)
    stopped: str = ""


@dataclass
class Judged:
    """A row's mean tracking error (m), closest distance (m) and the pair that reached it."""

    error: float
    closest: float
    pair: str


def run_interleaved(rows: dict[str, Row], steps: int, block: int) -> list[str]:
    """Each row in turn, ``block`` steps at a time; a row whose library raises stops there
    (its note says where and why). Nothing but the steps runs in between."""
    notes = []
    for start in range(0, steps, block):
        ks = range(start, min(start + block, steps))
        for name, row in rows.items():
            for k in ks:
                if row.stepper is None or row.stopped or (row.limit is not None and k >= row.limit):
                    break
                try:
                    seconds, q = row.stepper(k)
                except Exception as exc:  # e.g. pink's or mink's NoSolutionFound, qpik's InfeasibleError
                    row.stopped = f"{name} stopped at step {k}: {type(exc).__name__}: {exc}"
                    notes.append(row.stopped)
                    break
                row.times.append(seconds)
                row.visited.append((k, q))  # judged after the run: no other work between steps
    return notes


def _cell(value: float | None, width: int, digits: int = 1, suffix: str = "") -> str:
    if value is None or not math.isfinite(value):
        return f"{'n/a':>{width}}"
    return f"{value:>{width - len(suffix)}.{digits}f}{suffix}"


def print_table(title: str, rows: dict[str, Row], judged: dict[str, Judged], base: str, bare: str) -> None:
    """The table: step times (median, p99), their ratios to rows ``base`` and ``bare``,
    mean error and closest distance in mm, the closest pair."""

    def median(name: str) -> float:
        return float(np.median(rows[name].times)) if rows[name].times else math.nan

    print(title)
    print(
        f"| {'library':<26} | {'median µs':>9} | {'p99 µs':>8} | {'÷ (b)':>7} | {'÷ (a)':>7} "
        f"| {'mean error mm':>13} | closest mm | {'closest pair':<30} |"
    )
    print("|" + "|".join("-" * w for w in (28, 11, 10, 9, 9, 15, 12, 32)) + "|")
    for name, row in rows.items():
        t = np.array(row.times) * 1e6
        j = judged.get(name)
        print(
            f"| {name:<26} | {_cell(float(np.median(t)) if t.size else None, 9)} | "
            f"{_cell(float(np.percentile(t, 99)) if t.size else None, 8)} | "
            f"{_cell(median(name) / median(base), 7, 2, '×')} | "
            f"{_cell(median(name) / median(bare), 7, 2, '×')} | "
            f"{_cell(j.error * 1e3 if j else None, 13, 2)} | "
            f"{_cell(j.closest * 1e3 if j else None, 10, 2)} | {j.pair if j else 'n/a':<30} |"
        )


# -- the Panda --------------------------------------------------------------------------------


def panda(steps: int, block: int, pink_steps: int) -> None:
    robot = qpik.robots.panda()
    box = Obstacle(Box(BOX[1]), pose=qpik.spatial.translation(BOX[0]), name="box")
    avoid = qc.CollisionAvoidance([box], True, MIN_DISTANCE, INFLUENCE, GAIN)
    pairs = avoid.pairs(robot)
    monitor = PairDistances(robot, [box], self_collision=True, min_distance=MIN_DISTANCE)
    q0 = robot.q_neutral.copy()
    T0 = robot.fk(q0)
    target = circle(T0, 0.15, np.array([0.15, 0.0, 0.0]))
    rows = {
        "(a) qpik, no collision": Row(qpik_stepper(robot, None, target, q0)),
        "(b) qpik + collision": Row(qpik_stepper(robot, box, target, q0)),
    }
    notes = []
    try:
        import mujoco

        centre, size = BOX
        half, at = " ".join(map(str, size / 2)), " ".join(map(str, centre))
        xml = robot.to_mjcf().replace(
            "<worldbody>", f'<worldbody><geom name="box" type="box" size="{half}" pos="{at}"/>', 1
        )
        model = mujoco.MjModel.from_xml_string(xml)
        velocities = dict(zip(robot.joint_names, robot.v_max, strict=True))
        geom_pairs = [([p.a.name], [p.b.name]) for p in pairs]
        for gain in MINK_GAINS:
            step, _ = mink_stepper(model, (robot.tip, "site"), q0, geom_pairs, velocities, gain, target)
            rows[f"(c) mink, gain {gain:g}"] = Row(step)
    except ImportError as exc:
        notes.append(f"(c) mink: not run ({exc})")
    pink_step = pink_stepper(robot, pairs, target)
    if isinstance(pink_step, str):
        notes.append(f"(d) pink: {pink_step}")
    else:
        rows["(d) pink barrier"] = Row(pink_step, limit=pink_steps)
        notes.append(f"(d) pink ran the first {pink_steps} steps at most (it is slow)")
    notes += run_interleaved(rows, steps, block)
    judged = {}
    for name, row in rows.items():
        if not row.visited:
            continue
        distances = np.array([monitor.values(q) for _, q in row.visited])
        judged[name] = Judged(
            float(np.mean([np.linalg.norm(robot.fk(q)[:3, 3] - target(k)[:3, 3]) for k, q in row.visited])),
            float(distances.min()),
            monitor.pairs[int(np.argmin(distances.min(axis=0)))].name,
        )
    print_table(
        f"Panda, circle through a box: {len(pairs)} watched pairs (box and self), {steps} steps, "
        f"in turns of {block} step{'s' if block > 1 else ''}; closest distance: qpik's closed form",
        rows,
        judged,
        "(b) qpik + collision",
        "(a) qpik, no collision",
    )
    for note in notes:
        print(note)


# -- the UR10 ---------------------------------------------------------------------------------


def example_robot_data(subpath: str) -> tuple[Path, Path]:
    """The file ``subpath`` of example-robot-data's ``robots/`` folder and the folder that
    holds the package (for ``package://example-robot-data/...``): through the package's
    ``getModelPath`` where it has one, otherwise its cmeel prefix on ``sys.path``."""
    try:
        from example_robot_data import getModelPath  # type: ignore[import-not-found]

        robots = Path(getModelPath(subpath))
        if (robots / subpath).is_file():
            return robots / subpath, robots.parent.parent
    except ImportError:  # the cmeel wheel (6.x) ships the data without a Python module
        pass
    for entry in sys.path:
        share = Path(entry or ".") / "cmeel.prefix" / "share"
        if (share / UR10_PACKAGE / "robots" / subpath).is_file():
            return share / UR10_PACKAGE / "robots" / subpath, share
    raise FileNotFoundError(f"{subpath} of {UR10_PACKAGE}: pip install example-robot-data")


def resolve_package(uri: str, share: Path) -> Path:
    """A ``package://example-robot-data/...`` (or plain) mesh path as a file path."""
    prefix = "package://"
    if uri.startswith(prefix):
        return share / uri[len(prefix) :]
    return Path(uri)


def mujoco_model(urdf: Path, share: Path, box_centre: np.ndarray, box_size: np.ndarray) -> tuple[Any, str]:
    """The URDF in MuJoCo with the box: a copy without visuals, with absolute STL paths
    and a ``<mujoco><compiler .../></mujoco>`` element (static bodies kept, so ``tool0`` is
    a body); returns the model and a note on what was left out."""
    import mujoco

    root = ET.parse(urdf).getroot()
    dropped = []
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
        for collision in link.findall("collision"):
            mesh = collision.find("geometry/mesh")
            if mesh is None:
                continue
            path = resolve_package(mesh.get("filename", ""), share)
            if path.suffix.lower() != ".stl" or not path.is_file():
                link.remove(collision)  # MuJoCo reads STL (and OBJ/MSH) meshes only
                dropped.append(path.name)
            else:
                mesh.set("filename", str(path.resolve()))
    extension = ET.Element("mujoco")
    ET.SubElement(extension, "compiler", discardvisual="true", fusestatic="false", strippath="false")
    root.insert(0, extension)
    spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    spec.worldbody.add_geom(name="box", type=mujoco.mjtGeom.mjGEOM_BOX, size=box_size / 2, pos=box_centre)
    note = f"MuJoCo: left out the non-STL collision meshes {dropped}" if dropped else ""
    return spec.compile(), note


class Referee:
    """Signed distances of (b)'s pairs by Pinocchio and coal, independent of qpik: the
    URDF's collision meshes as loaded by Pinocchio (coal's assimp), their convex hulls by
    coal's qhull, the box as a ``coal.Box`` fixed to the world, GJK/EPA to 1e-9."""

    def __init__(
        self, urdf: Path, share: Path, pairs: Sequence[Pair], box: Obstacle, joint_names: Sequence[str]
    ) -> None:
        import coal
        import pinocchio as pin

        self.pin, self.coal = pin, coal
        self.model = pin.buildModelFromUrdf(str(urdf))
        self.data = self.model.createData()
        if list(self.model.names)[1:] != list(joint_names):
            raise ValueError(f"Pinocchio's joints {list(self.model.names)[1:]} are not {list(joint_names)}")
        self.geometry = pin.buildGeomFromUrdf(self.model, str(urdf), pin.COLLISION, package_dirs=[str(share)])
        by_frame: dict[str, int] = {}
        for i, item in enumerate(self.geometry.geometryObjects):
            if isinstance(item.geometry, coal.BVHModelBase):
                item.geometry.buildConvexHull(True, "Qt")
                item.geometry = item.geometry.convex
                by_frame[self.model.frames[item.parentFrame].name] = i
        if not isinstance(box.shape, Box):
            raise TypeError(f"the referee's obstacle is a box, not {box.shape!r}")
        self.box_id = self.geometry.addGeometryObject(
            pin.GeometryObject("box", 0, pin.SE3(box.pose), coal.Box(*box.shape.size))
        )
        self.geometry_data = pin.GeometryData(self.geometry)
        self.ids = [
            (by_frame[p.a.frame], self.box_id if isinstance(p.b, Obstacle) else by_frame[p.b.frame])
            for p in pairs
        ]
        self.names = [p.name for p in pairs]
        self.tool = self.model.getFrameId("tool0")
        self.request = coal.DistanceRequest()
        self.request.gjk_tolerance = 1e-9
        self.request.epa_tolerance = 1e-9

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The tool's position and every pair's signed distance (m) at ``q``."""
        pin, coal = self.pin, self.coal
        pin.framesForwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data)
        objects, placements = self.geometry.geometryObjects, self.geometry_data.oMg
        values = np.empty(len(self.ids))
        for k, (i, j) in enumerate(self.ids):
            result = coal.DistanceResult()
            values[k] = coal.distance(
                objects[i].geometry,
                coal.Transform3s(placements[i].rotation, placements[i].translation),
                objects[j].geometry,
                coal.Transform3s(placements[j].rotation, placements[j].translation),
                self.request,
                result,
            )
        return self.data.oMf[self.tool].translation.copy(), values


def ur10(steps: int, block: int) -> None:
    urdf, share = example_robot_data(UR10_URDF)
    robot = qpik.Robot.from_urdf(urdf, tip="tool0", package_dirs=[share])
    T0 = robot.fk(UR10_HOME)
    target = circle(T0, UR10_RADIUS, UR10_SHIFT)
    w = UR10_BOX_AT
    centre = T0[:3, 3] + UR10_SHIFT + UR10_RADIUS * np.array([np.sin(w), 0.0, np.cos(w) - 1.0])
    box = Obstacle(Box(UR10_BOX_SIZE), pose=qpik.spatial.translation(centre), name="box")
    pairs = qc.CollisionAvoidance([box], True, MIN_DISTANCE, INFLUENCE, GAIN).pairs(robot)
    referee = Referee(urdf, share, pairs, box, robot.joint_names)
    rows = {
        "(a) qpik, no collision": Row(qpik_stepper(robot, None, target, UR10_HOME)),
        "(b) qpik + meshes": Row(qpik_stepper(robot, box, target, UR10_HOME)),
    }
    notes = []
    with_capsules = getattr(robot, "with_capsules", None)
    if with_capsules is None:
        rows["(c) qpik + with_capsules()"] = Row(None)
        notes.append("(c) n/a: this qpik's Robot has no with_capsules()")
    else:
        try:
            capsules = with_capsules()
            rows["(c) qpik + with_capsules()"] = Row(qpik_stepper(capsules, box, target, UR10_HOME))
            watched = qc.CollisionAvoidance([box], True, MIN_DISTANCE, INFLUENCE, GAIN).pairs(capsules)
            notes.append(f"(c) watches {len(watched)} pairs of its capsules; judged on (b)'s meshes")
        except Exception as exc:  # a method still being written: say why, run the rest
            rows["(c) qpik + with_capsules()"] = Row(None)
            notes.append(f"(c) n/a: with_capsules() failed: {type(exc).__name__}: {exc}")
    try:
        import mujoco

        model, note = mujoco_model(urdf, share, centre, UR10_BOX_SIZE)
        if note:
            notes.append(note)
        order = np.array([model.jnt_qposadr[model.joint(n).id] for n in robot.joint_names])
        q0 = np.zeros(model.nq)
        q0[order] = UR10_HOME  # qpik's joint vector as MuJoCo's qpos
        meshes: dict[str, list[int]] = {}  # a link's mesh geoms (its body's: static bodies are kept)
        for g in range(model.ngeom):
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
                body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g])
                meshes.setdefault(body, []).append(g)
        box_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "box")
        geom_pairs = [
            (meshes[p.a.frame], [box_geom] if isinstance(p.b, Obstacle) else meshes[p.b.frame]) for p in pairs
        ]
        velocities = dict(zip(robot.joint_names, robot.v_max, strict=True))
        for gain in MINK_GAINS:
            step, kept = mink_stepper(model, ("tool0", "body"), q0, geom_pairs, velocities, gain, target)
            rows[f"(d) mink, gain {gain:g}"] = Row(step, order=order)
        left_out = [
            p.name
            for p, (group_a, group_b) in zip(pairs, geom_pairs, strict=True)
            if not any((min(a, b), max(a, b)) in kept for a in group_a for b in group_b)
        ]
        notes.append(f"(d) mink kept {len(pairs) - len(left_out)} of the {len(pairs)} pairs, not {left_out}")
    except ImportError as exc:
        notes.append(f"(d) mink: not run ({exc})")
    notes += run_interleaved(rows, steps, block)
    judged = {}
    for name, row in rows.items():
        if not row.visited:
            continue
        errors, distances = [], []
        for k, q in row.visited:
            tool, values = referee(q if row.order is None else q[row.order])
            errors.append(float(np.linalg.norm(tool - target(k)[:3, 3])))
            distances.append(values)
        table = np.array(distances)
        judged[name] = Judged(
            float(np.mean(errors)), float(table.min()), referee.names[int(np.argmin(table.min(axis=0)))]
        )
    n_box = sum(isinstance(p.b, Obstacle) for p in pairs)
    print_table(
        f"UR10 (example-robot-data, convex meshes), circle through a box: {len(pairs)} watched pairs "
        f"({n_box} with the box, {len(pairs) - n_box} self), {steps} steps, in turns of {block} "
        f"step{'s' if block > 1 else ''}; closest distance: Pinocchio + coal on the meshes' hulls",
        rows,
        judged,
        "(b) qpik + meshes",
        "(a) qpik, no collision",
    )
    for note in notes:
        print(note)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", choices=("panda", "ur10", "all"), default="all")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--pink-steps", type=int, default=300, help="pink is slow: fewer steps (Panda)")
    parser.add_argument(
        "--block", type=int, default=1, help="steps each library runs before the next takes its turn"
    )
    args = parser.parse_args()
    if args.scene in ("panda", "all"):
        panda(args.steps, args.block, args.pink_steps)
    if args.scene in ("ur10", "all"):
        if args.scene == "all":
            print()
        ur10(args.steps, args.block)


if __name__ == "__main__":
    main()
