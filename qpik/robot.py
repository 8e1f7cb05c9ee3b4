r"""``qpik.Robot``: a serial chain with limits, named frames and fast kinematics.

Build one from a DH table (:meth:`Robot.from_dh`), a URDF (:meth:`Robot.from_urdf`)
or take a built-in (``qpik.robots``). ``fk`` and ``jacobian`` evaluate one
compiled CasADi function per frame through preallocated buffers (see
:mod:`qpik.compiled`); the symbolic forms are in :attr:`Robot.symbolic`.

Threads: the kinematics (``fk``, ``jacobian``, ``fk_jacobian``) are correct from any
number of threads at once. The thread that made the robot uses its buffers directly;
every other thread gets buffers of its own on the same compiled code (made on its first
call for a frame, nothing compiled again), so no call waits for another and none reads
another's result.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import threading
import types
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np

from qpik._checks import float_array, joint_vector, positive, rigid_transform, vector_fast
from qpik.chain import Fixed, Frame, Joint, Move, Step, merge_fixed
from qpik.collision.capsule_fit import capsule_around
from qpik.collision.geometry import LinkGeometry
from qpik.collision.shapes import Shape
from qpik.collision.urdf_geometry import (
    PackageDirs,
    collision_elements,
    disabled_pairs,
    files_by_folder,
    missing_message,
    read_geometry,
)
from qpik.compiled import native_source, python_extension
from qpik.dh import Convention, DHRow, dh_chain
from qpik.exceptions import FrameNotFoundError, InvalidInputError
from qpik.kinematics import FrameEvaluator
from qpik.mjcf import write_mjcf
from qpik.symbolic_chain import SymbolicChain
from qpik.urdf import UrdfDocument, document, parse_urdf, write_urdf

_LIMITS = ("q_min", "q_max", "v_max", "a_max")


class _Fixed:
    """A robot's read-only array attribute (a limit or ``q_neutral``): reading gives the
    array (not writeable), assigning raises and says how to get other limits."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __get__(self, robot: Robot | None, owner: type) -> Any:
        return self if robot is None else robot._arrays[self.name]

    def __set__(self, robot: Robot, value: Any) -> None:
        raise AttributeError(
            f"{self.name} of a robot is read-only (controllers are built on it); "
            f"robot.with_limits({self.name}=...) gives a robot with other limits"
        )


class Robot:
    """A serial kinematic chain of revolute and prismatic joints.

    Most users build robots with :meth:`from_dh`, :meth:`from_urdf` or ``qpik.robots``;
    the constructor takes the chain itself (:mod:`qpik.chain`). ``jit=False`` keeps
    every compiled function of this robot (its kinematics and its controllers'
    problems) in CasADi's virtual machine.

    Args:
        joints: the chain's joints in order, base to tip (:class:`qpik.chain.Joint`, each
            with its limits).
        steps: the chain's fixed transforms, joint motions and named frames in order
            (:mod:`qpik.chain`).
        tip: the default frame of ``fk``, ``jacobian`` and tasks (default the last frame).
        name: the robot's name, used in messages and exported models.
        q_neutral: the neutral configuration, shape ``(n,)`` (rad or m; default mid-range
            where both limits are finite, else 0 moved inside the one limit).
        dh: the DH rows it was made from, kept for reference (:meth:`from_dh`).
        convention: ``"standard"`` or ``"modified"``, with ``dh``.
        jit: compile with CasADi's JIT when a C compiler is present.

    Raises:
        FrameNotFoundError: ``tip`` is not one of the chain's frames.
        InvalidInputError: the chain is malformed or ``q_neutral`` is outside the limits.

    Attributes:
        n (int): the number of joints.
        joint_names (tuple[str, ...]): the joints' names, base to tip.
        frame_names (tuple[str, ...]): every named frame of the chain.
        q_min (numpy.ndarray): lower position limits, shape ``(n,)``, rad (revolute) or
            m (prismatic); read-only, like every limit (:meth:`with_limits` changes them).
        q_max (numpy.ndarray): upper position limits, shape ``(n,)``, rad or m.
        v_max (numpy.ndarray): velocity limits, shape ``(n,)``, rad/s or m/s.
        a_max (numpy.ndarray): acceleration limits, shape ``(n,)``, rad/s² or m/s².
        q_neutral (numpy.ndarray): the neutral configuration, shape ``(n,)``.
        tip (str): the default frame.
        name (str): as given.
        dh (tuple | None): the DH rows of a DH robot.
        convention (str | None): the DH convention of a DH robot.
    """

    def __init__(
        self,
        joints: Sequence[Joint],
        steps: Sequence[Step],
        tip: str | None = None,
        name: str = "robot",
        q_neutral: Sequence[float] | None = None,
        dh: tuple[DHRow, ...] | None = None,
        convention: Convention | None = None,
        jit: bool = True,
    ) -> None:
        self.joints = tuple(joints)
        self.steps = tuple(merge_fixed(list(steps)))
        self.name = name
        self.dh = dh
        self.convention = convention
        self.jit = jit
        _check_model(self.joints, self.steps)
        self.n = len(self.joints)
        self.joint_names = tuple(j.name for j in self.joints)
        self.frame_names = tuple(s.name for s in self.steps if isinstance(s, Frame))
        self.tip = self.frame_names[-1] if tip is None else tip
        if self.tip not in self.frame_names:
            raise FrameNotFoundError(self.tip, self.frame_names)
        limits = {key: np.array([getattr(j, key) for j in self.joints]) for key in _LIMITS}
        lo, hi = limits["q_min"], limits["q_max"]
        if q_neutral is None:
            finite = np.isfinite(lo) & np.isfinite(hi)
            # mid-range where both limits are finite, otherwise 0 moved inside the one limit
            centre = 0.5 * (np.where(finite, lo, 0.0) + np.where(finite, hi, 0.0))
            neutral = np.clip(centre, lo, hi)
        else:
            neutral = joint_vector(q_neutral, self.n, "q_neutral").copy()
            if np.any(neutral < lo) or np.any(neutral > hi):
                raise InvalidInputError(f"q_neutral {neutral} is outside the joint limits")
        limits["q_neutral"] = neutral
        for array in limits.values():
            array.setflags(write=False)
        self._arrays = limits
        self._shape = (self.n,)
        self._geometry: list[LinkGeometry] = []
        self._disabled: set[frozenset[str]] = set()
        self._missing: dict[str, tuple[str, ...]] = {}
        self._symbolic: SymbolicChain | None = None
        # per frame (None: the tip): the evaluators of the thread that made the robot, and
        # each other thread's own (clones of the same compiled code, see _build_evaluator)
        self._owner = threading.get_ident()
        self._evaluators: dict[str | None, FrameEvaluator] = {}
        self._local = threading.local()
        self._prototypes: dict[str, FrameEvaluator] = {}  # built once per frame, for the owner
        self._building = threading.RLock()

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        """Pickled as its model (chain, limits, geometry and the record of missing shapes),
        so that it travels to worker processes (:func:`qpik.solve_ik_batch`); compiled
        functions are rebuilt there (from the disk cache)."""
        model = (
            self.joints,
            self.steps,
            self.tip,
            self.name,
            self.q_neutral,
            self.dh,
            self.convention,
            self.jit,
        )
        return _rebuild, (model, tuple(self._geometry), tuple(self._disabled), tuple(self._missing.items()))

    # -- limits -------------------------------------------------------------------------------

    q_min = _Fixed("q_min")
    q_max = _Fixed("q_max")
    v_max = _Fixed("v_max")
    a_max = _Fixed("a_max")
    q_neutral = _Fixed("q_neutral")

    def with_limits(self, **limits: Any) -> Robot:
        """A copy of this robot (geometry included) with other limits: any of ``q_min``,
        ``q_max``, ``v_max``, ``a_max`` (a number for every joint or one per joint; inf
        for none) and ``q_neutral``. A robot's limits are read-only, so that no
        controller built on it can miss a change; this is how to change them.

        >>> arm = qpik.robots.ur5e().with_limits(a_max=10.0, v_max=[1.0] * 6)

        Args:
            **limits: ``q_min``, ``q_max`` (rad or m), ``v_max`` (rad/s or m/s), ``a_max``
                (rad/s² or m/s²), each a number or shape ``(n,)``; ``q_neutral`` shape ``(n,)``.

        Returns:
            Robot: the new robot; this one is unchanged.

        Raises:
            InvalidInputError: an unknown keyword or a value of the wrong shape.
        """
        unknown = set(limits) - {*_LIMITS, "q_neutral"}
        if unknown:
            raise InvalidInputError(f"with_limits takes {(*_LIMITS, 'q_neutral')}, got {sorted(unknown)}")
        values = {}
        for key in set(limits) - {"q_neutral"}:
            array = float_array(limits[key], key)
            if array.shape not in ((), (self.n,)):
                raise InvalidInputError(f"{key} must be one number or {self.n}, got shape {array.shape}")
            values[key] = np.broadcast_to(array, (self.n,))
        joints = [
            dataclasses.replace(joint, **{key: float(value[i]) for key, value in values.items()})  # type: ignore[arg-type]
            for i, joint in enumerate(self.joints)
        ]
        neutral = limits.get("q_neutral")
        if neutral is None:  # the old one, moved inside new position limits if need be
            neutral = np.clip(self.q_neutral, [j.q_min for j in joints], [j.q_max for j in joints])
        robot = Robot(joints, self.steps, self.tip, self.name, neutral, self.dh, self.convention, self.jit)
        return self._collision_model_to(robot)

    def with_capsules(self) -> Robot:
        """A copy of this robot whose mesh shapes are each replaced by one capsule that holds
        every vertex of the mesh (a ball where that is smaller), fitted as
        :func:`qpik.collision.capsule_fit.fit_capsule` says: the capsule of least volume
        found along the mesh's principal axes, refined over the axis. The other shapes,
        the pairs left out and the record of missing shapes are kept. Capsule pairs have
        closed-form distances: faster collision rows, at the price of a looser model (on
        real arms a capsule's volume is one to a few times its mesh's hull's), so the arm
        keeps farther from obstacles and itself than ``min_distance`` says."""
        robot = Robot(
            self.joints, self.steps, self.tip, self.name, self.q_neutral, self.dh, self.convention, self.jit
        )
        return self._collision_model_to(robot, [capsule_around(item) for item in self._geometry])

    def _collision_model_to(self, robot: Robot, geometry: Iterable[LinkGeometry] | None = None) -> Robot:
        """``robot`` given this robot's collision model (or ``geometry`` in its place)."""
        robot._geometry = list(self._geometry if geometry is None else geometry)
        robot._disabled = set(self._disabled)
        robot._missing = dict(self._missing)
        return robot

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def from_dh(
        cls,
        rows: Iterable[Any],
        convention: Convention = "standard",
        tool: Any = None,
        base: Any = None,
        name: str = "dh_robot",
        q_neutral: Sequence[float] | None = None,
    ) -> Robot:
        """A robot from a DH table (see :mod:`qpik.dh` for the row format and conventions).

        ``tool`` is a 4×4 transform from the last DH frame to the ``tool`` frame;
        ``base`` places the ``base`` frame in the world.

        Args:
            rows: one row per joint (:mod:`qpik.dh`): lengths in m, angles in rad, with the
                joint's type and limits.
            convention: ``"standard"`` (distal) or ``"modified"`` (proximal, Craig's) DH.
            tool: 4×4 transform from the last DH frame to the ``tool`` frame (default identity).
            base: 4×4 pose of the ``base`` frame in the world (default identity).
            name: the robot's name.
            q_neutral: the neutral configuration, shape ``(n,)`` (rad or m).

        Returns:
            Robot: frames ``base``, ``link1`` … ``linkN`` and ``tool`` (the tip).

        Raises:
            InvalidInputError: a malformed row or transform.
        """
        tool_T = None if tool is None else rigid_transform(tool, "tool")
        base_T = None if base is None else rigid_transform(base, "base")
        joints, steps, table = dh_chain(rows, convention, tool_T, base_T)
        return cls(joints, steps, tip="tool", name=name, q_neutral=q_neutral, dh=table, convention=convention)

    @classmethod
    def from_urdf(
        cls,
        source: str | Path,
        base: str | None = None,
        tip: str | None = None,
        name: str | None = None,
        geometry: bool | Literal["capsules"] = True,
        srdf: str | Path | None = None,
        package_dirs: PackageDirs = (),
    ) -> Robot:
        """A robot from a URDF file path (a ``.xacro`` one is expanded through the ``xacro``
        package) or XML string: the chain from ``base`` (default the root link) to ``tip``
        (required when the tree branches). See :mod:`qpik.urdf`.

        The ``<collision>`` shapes of the chain's links become :attr:`geometry` (see
        :mod:`qpik.collision.urdf_geometry`). Mesh files are found as ROS and Pinocchio find
        them: ``package://`` through ``package_dirs`` (one folder or several),
        ``ROS_PACKAGE_PATH``, ``AMENT_PREFIX_PATH`` and the URDF's own ancestor folders.
        Geometry never stops the kinematics: a mesh that cannot be found or read leaves
        its link without that shape, one warning (``UserWarning``) names the files and
        says how to pass ``package_dirs``, and :attr:`missing_geometry` keeps the record,
        so that collision checking on this robot raises until the shapes are there
        (:meth:`check_geometry`). ``geometry=False`` reads kinematics only;
        ``geometry="capsules"`` replaces each mesh by its bounding capsule
        (:meth:`with_capsules`). An ``srdf`` file or text adds its ``<disable_collisions>``
        pairs (:meth:`disable_collisions`).

        Args:
            source: a path to a ``.urdf`` or ``.xacro`` file, or URDF XML text.
            base: the chain's first link (default the root link).
            tip: the chain's last link and the robot's default frame (required when the
                tree branches).
            name: the robot's name (default the URDF's).
            geometry: ``True`` reads the ``<collision>`` shapes, ``False`` kinematics only,
                ``"capsules"`` each mesh as its bounding capsule.
            srdf: an SRDF path or text whose ``<disable_collisions>`` pairs are left out.
            package_dirs: folders where ``package://`` names are looked up, one or several.

        Returns:
            Robot: its frames are the chain's link names.

        Raises:
            InvalidInputError: the URDF cannot be read, ``base`` or ``tip`` is not one of its
                links, or no chain of moving joints runs from ``base`` to ``tip``.
        """
        if geometry not in (True, False, "capsules"):
            raise InvalidInputError(f"geometry must be True, False or 'capsules', got {geometry!r}")
        urdf = document(source)
        model = parse_urdf(urdf, base=base, tip=tip)
        robot = cls(model.joints, model.steps, tip=model.tip, name=name or model.name)
        if geometry:
            robot._add_urdf_geometry(urdf, package_dirs, capsules=geometry == "capsules")
        if srdf is not None:
            frames = set(robot.frame_names)
            robot.disable_collisions([(a, b) for a, b in disabled_pairs(srdf) if a in frames and b in frames])
        return robot

    def _add_urdf_geometry(self, urdf: UrdfDocument, package_dirs: PackageDirs, capsules: bool) -> None:
        """Attach the URDF's collision shapes of this robot's links (meshes as their bounding
        capsules with ``capsules``); record the meshes that could not be loaded and warn once,
        at the caller of :meth:`from_urdf`."""
        read = read_geometry(urdf, self.frame_names, package_dirs)
        self.add_geometry([capsule_around(item) for item in read.shapes] if capsules else read.shapes)
        for item in read.missing:
            self._missing[item.link] = (*self._missing.get(item.link, ()), item.filename)
        if read.missing:
            where = urdf.path.name if urdf.path is not None else "URDF"
            consequence = "the kinematics are complete; collision checking refuses the robot until they load"
            warnings.warn(
                f"{where}: {missing_message(read.missing, 'collision', consequence)}",
                UserWarning,
                stacklevel=3,
            )

    def to_urdf(self) -> str:
        """The model as URDF text, loadable by Pinocchio, MuJoCo or :meth:`from_urdf`; the
        geometry as ``<collision>`` elements (a capsule as a cylinder and two spheres)."""
        return write_urdf(self.name, self.joints, self.steps, collision_elements(self.geometry))

    def to_mjcf(self) -> str:
        """The model as MuJoCo XML: a body per joint, a site per frame (named as the frame)
        and a geom per collision shape (named as the shape)."""
        return write_mjcf(self.name, self.joints, self.steps, self.geometry)

    # -- collision model ----------------------------------------------------------------------

    @property
    def geometry(self) -> tuple[LinkGeometry, ...]:
        """The collision model, shapes attached to frames (see :meth:`attach`). Controllers
        read it when they are built."""
        return tuple(self._geometry)

    @property
    def missing_geometry(self) -> Mapping[str, tuple[str, ...]]:
        """The links whose URDF shapes could not be loaded (read-only), link name → the mesh
        files, as the URDF names them. Empty when the model is complete."""
        return types.MappingProxyType(dict(self._missing))

    def check_geometry(self) -> None:
        """Raise :class:`~qpik.InvalidInputError` naming the links and files when
        :attr:`missing_geometry` is not empty: collision checking on this model would leave
        those links unprotected. Collision pairs (:class:`~qpik.constraints.CollisionAvoidance`,
        :func:`~qpik.collision.distances`) and the viewer's collision view call it."""
        if self._missing:
            files = files_by_folder(file for group in self._missing.values() for file in group)
            raise InvalidInputError(
                f"robot {self.name!r} lacks the collision shapes of links {', '.join(self._missing)} "
                f"(meshes not loaded: {files}), so collision checking would leave them unprotected: "
                "load it with package_dirs (command line: --package-dir DIR) so that those files are "
                "found, or give the links shapes (robot.clear_geometry(), then robot.attach(...))"
            )

    def attach(self, frame: str, shape: Shape, offset: Any = None, name: str | None = None) -> LinkGeometry:
        """Attach ``shape`` to ``frame`` at ``offset``.

        Args:
            frame: the frame the shape moves with.
            shape: the shape (:mod:`qpik.collision.shapes`), in m.
            offset: 4×4 pose of the shape in the frame (default identity).
            name: a name unique on this robot (default ``"<frame>_<k>"``).

        Returns:
            LinkGeometry: the attached item.

        Raises:
            FrameNotFoundError: ``frame`` is not one of the robot's frames.
            InvalidInputError: the robot already has geometry named ``name``.
        """
        if frame not in self.frame_names:
            raise FrameNotFoundError(frame, self.frame_names)
        name = f"{frame}_{len(self._geometry)}" if name is None else name
        if any(g.name == name for g in self._geometry):
            raise InvalidInputError(f"the robot already has geometry named {name!r}")
        item = LinkGeometry(name, frame, shape, np.eye(4) if offset is None else offset)
        self._geometry.append(item)
        return item

    def add_geometry(self, items: Iterable[LinkGeometry]) -> None:
        """Attach each of ``items`` (a model such as
        :func:`~qpik.collision.capsules_between_origins` makes).

        Args:
            items: the shapes with their frames, offsets and names (:class:`LinkGeometry`).
        """
        for item in items:
            self.attach(item.frame, item.shape, item.offset, item.name)

    def clear_geometry(self) -> None:
        """Remove every attached shape, and the record of the ones that could not be loaded
        (:attr:`missing_geometry`): the model is the caller's to build again."""
        self._geometry.clear()
        self._missing.clear()

    def disable_collisions(self, pairs: Iterable[tuple[str, str]]) -> None:
        """Never check the shapes of these pairs of frames against each other (an SRDF's
        ``<disable_collisions>``).

        Args:
            pairs: pairs of frame names.

        Raises:
            FrameNotFoundError: a name is not one of the robot's frames.
        """
        for a, b in pairs:
            for frame in (a, b):
                if frame not in self.frame_names:
                    raise FrameNotFoundError(frame, self.frame_names)
            self._disabled.add(frozenset((a, b)))

    @property
    def disabled_collisions(self) -> frozenset[frozenset[str]]:
        """The frame pairs :meth:`disable_collisions` left out."""
        return frozenset(self._disabled)

    # -- kinematics ---------------------------------------------------------------------------

    @property
    def symbolic(self) -> SymbolicChain:
        """The symbolic (CasADi SX) kinematics, ``pose(frame)`` and ``jacobian(frame, offset)``."""
        if self._symbolic is None:
            with self._building:  # one chain, whichever thread asks first
                if self._symbolic is None:
                    self._symbolic = SymbolicChain(self.joints, self.steps)
        return self._symbolic

    def _evaluate(self, q: Any, frame: str | None) -> FrameEvaluator:
        # this thread's evaluators: for the owner, whose buffers no other thread touches,
        # one comparison of thread ids
        evaluators = self._evaluators if threading.get_ident() == self._owner else self._thread_evaluators()
        evaluator = evaluators.get(frame)  # None is the tip's key too
        if evaluator is None:
            evaluator = self._build_evaluator(frame, evaluators)
        q = vector_fast(q, self._shape, "q")
        evaluator.q[...] = q
        evaluator.trigger()
        if not math.isfinite(evaluator.q_sum.item()):  # sum(q) is NaN/inf iff some q is (or huge)
            joint_vector(q, self.n)
        return evaluator

    def _thread_evaluators(self) -> dict[str | None, FrameEvaluator]:
        """The evaluators of the calling thread (not the owner), by frame."""
        try:
            return self._local.evaluators  # type: ignore[no-any-return]
        except AttributeError:
            self._local.evaluators = {}
            return self._local.evaluators  # type: ignore[no-any-return]

    def _build_evaluator(
        self, frame: str | None, evaluators: dict[str | None, FrameEvaluator]
    ) -> FrameEvaluator:
        """The frame's evaluator for the thread whose table ``evaluators`` is: the compiled
        prototype itself for the owner, a clone of it (own buffers) for any other thread."""
        name = self.tip if frame is None else frame
        if name not in self.frame_names:
            raise FrameNotFoundError(name, self.frame_names)
        evaluator = evaluators.get(name)
        if evaluator is None:
            with self._building:  # compiled (or loaded) once per frame, whichever thread asks
                prototype = self._prototypes.get(name)
                if prototype is None:
                    prototype = self._prototypes[name] = FrameEvaluator(self.symbolic, name, self.jit)
            evaluator = prototype if evaluators is self._evaluators else prototype.clone()
        evaluators[name] = evaluators[frame] = evaluator
        return evaluator

    def fk(self, q: Any, frame: str | None = None) -> np.ndarray:
        """Forward kinematics.

        Args:
            q: joint positions, shape ``(n,)`` (rad or m).
            frame: a frame name (default the tip).

        Returns:
            numpy.ndarray: the 4×4 pose of ``frame`` in the world frame (m).

        Raises:
            FrameNotFoundError: ``frame`` is not one of the robot's frames.
            InvalidInputError: ``q`` has the wrong shape or is not finite.
        """
        return self._evaluate(q, frame).pose.copy()

    def jacobian(self, q: Any, frame: str | None = None) -> np.ndarray:
        """The geometric Jacobian of ``frame``'s origin, world-aligned.

        Args:
            q: joint positions, shape ``(n,)`` (rad or m).
            frame: a frame name (default the tip).

        Returns:
            numpy.ndarray: shape ``(6, n)``, rows ``[linear; angular]``: ``J @ qd`` is the
            frame's twist (m/s; rad/s) in the world frame.

        Raises:
            FrameNotFoundError: ``frame`` is not one of the robot's frames.
            InvalidInputError: ``q`` has the wrong shape or is not finite.
        """
        return self._evaluate(q, frame).jac.copy()

    def twist_rows(self, frame: str | None = None, position_only: bool = False) -> tuple[int, ...]:
        """The rows of ``frame``'s twist ``[v; ω]`` (0–5) it can move along at all: the rows
        of its Jacobian that are not zero in every configuration (symbolically). A planar
        arm in the xy plane gives (0, 1, 5); with ``position_only``, (0, 1). Measures of a
        Jacobian (Yoshikawa's manipulability, singular directions) are meant on these rows:
        on all six, a planar arm's manipulability is 0 everywhere.

        Args:
            frame: a frame name (default the tip).
            position_only: only the linear rows 0–2.

        Returns:
            tuple[int, ...]: the row indices, ascending.
        """
        J = self.symbolic.jacobian(self.tip if frame is None else frame)
        rows = range(3) if position_only else range(6)
        return tuple(i for i in rows if not all(J[i, j].is_zero() for j in range(self.n)))

    def fk_jacobian(self, q: Any, frame: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(fk(q, frame), jacobian(q, frame))`` from one evaluation.

        Args:
            q: joint positions, shape ``(n,)`` (rad or m).
            frame: a frame name (default the tip).

        Returns:
            tuple[numpy.ndarray, numpy.ndarray]: the 4×4 pose and the 6×n Jacobian.
        """
        evaluator = self._evaluate(q, frame)
        return evaluator.pose.copy(), evaluator.jac.copy()

    def integrate(self, q: Any, qd: Any, dt: float) -> np.ndarray:
        r"""One explicit Euler step :math:`q + \Delta t\,\dot q` (all joints are in R).

        Args:
            q: joint positions, shape ``(n,)`` (rad or m).
            qd: joint velocities, shape ``(n,)`` (rad/s or m/s).
            dt: the step, s (a positive float).

        Returns:
            numpy.ndarray: the next joint positions, shape ``(n,)``.

        Raises:
            InvalidInputError: a wrong shape, a non-finite value or ``dt`` not positive.
        """
        compiled = _compiled_integrate()
        if compiled is not None:  # arrays of the usual kind and a finite answer, in one call
            out = compiled(q, qd, dt, self.n)
            if out is not None:
                return out
        q = vector_fast(q, self._shape, "q")
        qd = vector_fast(qd, self._shape, "qd")
        if type(dt) is not float or not 0.0 < dt < math.inf:
            dt = positive(dt, "dt")
        out = qd * dt
        out += q
        if not math.isfinite(out @ out):  # NaN or inf somewhere (or a huge value): say which
            joint_vector(q, self.n, "q")
            joint_vector(qd, self.n, "qd")
        return out

    def __repr__(self) -> str:
        kinds = "".join("R" if j.kind == "revolute" else "P" for j in self.joints)
        return f"Robot({self.name!r}, n={self.n}, joints={kinds}, tip={self.tip!r})"


@functools.cache
def _compiled_integrate() -> Callable[[Any, Any, Any, int], np.ndarray | None] | None:
    """:meth:`Robot.integrate`'s step as an extension function (``native/integrate.c``:
    the new array for float64 arrays of the usual kind, a float dt and a finite answer,
    else None for the Python step), or None without a compiler or Python's headers."""
    module = python_extension("qpik_integrate", native_source("qpik", "integrate.c"))
    return None if module is None else module.integrate  # type: ignore[no-any-return]


def _check_model(joints: tuple[Joint, ...], steps: tuple[Step, ...]) -> None:
    """Reject models that cannot be right: duplicate names, bad limits, joints not moved once."""
    if not joints:
        raise InvalidInputError("a robot needs at least one joint")
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise InvalidInputError(f"joint names must be unique, got {names}")
    frames = [s.name for s in steps if isinstance(s, Frame)]
    if len(set(frames)) != len(frames):
        raise InvalidInputError(f"frame names must be unique, got {frames}")
    if not frames:
        raise InvalidInputError("a robot needs at least one named frame")
    moved = sorted(s.joint for s in steps if isinstance(s, Move))
    if moved != list(range(len(joints))):
        raise InvalidInputError(f"every joint must move exactly once along the chain, got {moved}")
    for j in joints:
        for attr in ("q_min", "q_max", "v_max", "a_max", "offset"):
            if math.isnan(getattr(j, attr)):
                raise InvalidInputError(f"joint {j.name!r}: {attr} is NaN")
        if not j.q_min <= j.q_max:
            raise InvalidInputError(f"joint {j.name!r}: q_min {j.q_min} > q_max {j.q_max}")
        if not (j.v_max > 0 and j.a_max > 0):
            raise InvalidInputError(f"joint {j.name!r}: v_max and a_max must be > 0")
        axis = np.asarray(j.axis, dtype=float)
        if axis.shape != (3,) or not np.all(np.isfinite(axis)) or abs(np.linalg.norm(axis) - 1) > 1e-9:
            raise InvalidInputError(f"joint {j.name!r}: axis must be a unit 3-vector, got {j.axis}")
    for s in steps:
        if isinstance(s, Fixed):
            rigid_transform(s.transform, "fixed transform")


def _rebuild(
    model: tuple[Any, ...],
    geometry: tuple[Any, ...],
    disabled: tuple[Any, ...],
    missing: tuple[tuple[str, tuple[str, ...]], ...] = (),
) -> Robot:
    """A robot from what :meth:`Robot.__reduce__` kept."""
    robot = Robot(*model)
    robot._geometry = list(geometry)
    robot._disabled = set(disabled)
    robot._missing = dict(missing)
    return robot
