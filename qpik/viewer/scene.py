r"""A live 3D view of a robot in the browser (viser, the optional ``view`` extra).

:class:`Viewer` draws the arm from its collision geometry (every shape of
``robot.geometry`` in its link's pose; capsules between its frames when it has none),
the obstacles, a grid, and a gizmo for the
target that a person drags in the page. :meth:`Viewer.show` moves the links to a
configuration and colours the hand by the manipulability there (green when far from a
singularity, red at one: the inverse condition number of J on the twist rows the hand
moves along), also printed in the side panel. :meth:`Viewer.follow` runs a controller
on the gizmo in real time; ``qpik view ROBOT`` does that from the command line.
"""

from __future__ import annotations

import errno
import socket
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from qpik import spatial
from qpik.collision.geometry import LinkGeometry, capsules_between_origins
from qpik.collision.obstacle import Obstacle
from qpik.collision.pairs import placed
from qpik.collision.urdf_geometry import PackageDirs, missing_message, read_geometry
from qpik.exceptions import InvalidInputError
from qpik.manipulability import manipulability
from qpik.robot import Robot
from qpik.viewer.meshes import triangles

_ARM, _OBSTACLE = (170, 180, 195), (230, 150, 60)


def _colour(score: float) -> tuple[int, int, int]:
    """Red (0, singular) to green (≥ 0.2, well conditioned)."""
    s = float(np.clip(score / 0.2, 0.0, 1.0))
    return int(220 * (1 - s) + 40 * s), int(60 * (1 - s) + 190 * s), 60


class Viewer:
    """The robot, its obstacles and a target gizmo in a viser scene at ``http://host:port``.

    ``frame`` is the hand (default the tip): its shapes take the manipulability colour and
    the gizmo starts at its pose. ``shapes`` replaces what is drawn (default the collision
    geometry, refused with :class:`~qpik.InvalidInputError` when some of its meshes could
    not be loaded: :meth:`~qpik.Robot.check_geometry`), e.g. ``visual_shapes(urdf, robot)``.
    ``port`` 0 picks a free port (``url`` says which).
    """

    def __init__(
        self,
        robot: Robot,
        obstacles: Sequence[Obstacle] = (),
        host: str = "127.0.0.1",
        port: int = 8080,
        frame: str | None = None,
        shapes: Sequence[LinkGeometry] | None = None,
    ) -> None:
        try:
            import viser
        except ImportError:
            raise InvalidInputError("the viewer needs viser: pip install -e '.[view]'") from None
        self.robot = robot
        self.drawn = _drawn(robot, shapes)
        self.frame = robot.tip if frame is None else frame
        if self.frame not in robot.frame_names:
            raise InvalidInputError(f"frame {self.frame!r} is not one of {robot.frame_names}")
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise InvalidInputError(f"port must be 0-65535 (0: any free one), got {port!r}")
        port = port or _free_port(host)
        _check_bindable(host, port)  # viser's server thread would die on it and leave us waiting
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.port = self.server.get_port()  # another one when that port is taken
        self.url = f"http://{host}:{self.port}"
        self._aim_at(0.5 * robot.fk(robot.q_neutral, self.frame)[:3, 3])  # between the base and the hand
        self.server.scene.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1, section_size=0.5)
        self._rows = list(robot.twist_rows(self.frame))
        self._hand = {g.name for g in self.drawn if g.frame == self.frame}
        self._links = self._draw_links()
        self.obstacles = self._draw_obstacles(obstacles)
        self.gizmo = self.server.scene.add_transform_controls("/target", scale=0.15)
        self._readout = self.server.gui.add_markdown("manipulability: –")
        self.q = robot.q_neutral.copy()
        self.show(self.q)
        self.set_target(robot.fk(self.q, self.frame))

    def _aim_at(self, middle: np.ndarray) -> None:
        """Each page opens looking at the point ``middle`` from the front right."""

        @self.server.on_client_connect
        def _aim(client: Any) -> None:
            client.camera.up_direction = (0.0, 0.0, 1.0)
            client.camera.position = tuple(middle + np.array([1.3, -1.3, 0.6]))
            client.camera.look_at = tuple(middle)

    def _draw_links(self) -> dict[str, Any]:
        """The scene's handle of each drawn shape, by its name."""
        links: dict[str, Any] = {}
        for item in self.drawn:
            vertices, faces = triangles(item.shape)
            links[item.name] = self.server.scene.add_mesh_simple(
                f"/robot/{item.name}", vertices, faces, color=_ARM, side="double"
            )
        return links

    def _draw_obstacles(self, obstacles: Sequence[Obstacle]) -> tuple[Obstacle, ...]:
        """The obstacles, drawn at their poses."""
        for obstacle in obstacles:
            vertices, faces = triangles(obstacle.shape)
            handle = self.server.scene.add_mesh_simple(
                f"/obstacles/{obstacle.name}", vertices, faces, color=_OBSTACLE, opacity=0.7, side="double"
            )
            _place(handle, obstacle.pose)
        return tuple(obstacles)

    def show(self, q: Any) -> float:
        """Move the links to ``q``; colour the hand and print the manipulability there, which
        is returned."""
        self.q = np.array(q, dtype=float)
        J = self.robot.jacobian(self.q, self.frame)[self._rows]
        score = manipulability(J, "inverse_condition")
        with self.server.atomic():
            for item in self.drawn:
                handle = self._links[item.name]
                _place(handle, placed(self.robot, item, self.q))
                if item.name in self._hand:
                    handle.color = _colour(score)
        self._readout.content = f"**{self.robot.name}**  \nmanipulability (inverse condition): {score:.3f}"
        return score

    @property
    def target(self) -> np.ndarray:
        """The gizmo's pose (4×4): where a person dragged it."""
        w, x, y, z = self.gizmo.wxyz
        return spatial.transform(
            spatial.matrix_from_quat(np.array([w, x, y, z])), np.array(self.gizmo.position)
        )

    def set_target(self, T: Any) -> None:
        """Put the gizmo at the pose ``T`` (4×4)."""
        T = np.asarray(T, dtype=float)
        self.gizmo.position = tuple(T[:3, 3])
        self.gizmo.wxyz = tuple(spatial.quat_from_matrix(T[:3, :3]))

    def link_poses(self) -> dict[str, np.ndarray]:
        """Each shape's pose (4×4) as the scene holds it now."""
        out = {}
        for name, handle in self._links.items():
            w, x, y, z = handle.wxyz
            out[name] = spatial.transform(
                spatial.matrix_from_quat(np.array([w, x, y, z])), np.array(handle.position)
            )
        return out

    def follow(
        self,
        step: Callable[[np.ndarray, np.ndarray, float], np.ndarray],
        rate: float = 100.0,
        duration: float | None = None,
    ) -> np.ndarray:
        """Run in real time at ``rate`` Hz: every tick, ``q̇ = step(q, target, dt)`` (a
        controller given the gizmo's pose), integrate, show. Until ``duration`` seconds
        have passed (None: until interrupted); returns the last q."""
        dt, start = 1.0 / rate, time.perf_counter()
        tick = start
        while duration is None or time.perf_counter() - start < duration:
            q = self.robot.integrate(self.q, step(self.q, self.target, dt), dt)
            self.show(q)
            tick += dt
            time.sleep(max(0.0, tick - time.perf_counter()))
        return self.q

    def close(self) -> None:
        self.server.stop()


def _drawn(robot: Robot, shapes: Sequence[LinkGeometry] | None) -> tuple[LinkGeometry, ...]:
    """What is drawn: ``shapes`` (a URDF's visual meshes, say), else the collision model
    (whole: a link without its shapes would look unprotected), else (a URDF without
    <collision>) 3 cm capsules between the frames, for the eye only."""
    if not shapes:
        robot.check_geometry()
    return tuple(shapes or robot.geometry or capsules_between_origins(robot, 0.03))


def _place(handle: Any, T: np.ndarray) -> None:
    handle.position = tuple(T[:3, 3])
    handle.wxyz = tuple(spatial.quat_from_matrix(T[:3, :3]))


def _free_port(host: str = "127.0.0.1") -> int:
    with socket.socket() as probe:
        try:
            probe.bind((host, 0))
        except OSError as exc:
            raise InvalidInputError(f"cannot serve the viewer on {host}: {exc.strerror or exc}") from None
        return int(probe.getsockname()[1])


def _check_bindable(host: str, port: int) -> None:
    """Raise :class:`~qpik.InvalidInputError` when the viewer cannot serve at ``host:port``
    (a port below 1024 without the right, an address not of this machine, ...); a port
    another program holds is fine: viser then takes the next free one."""
    with socket.socket() as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as exc:
            if exc.errno != errno.EADDRINUSE:
                raise InvalidInputError(
                    f"cannot serve the viewer at {host}:{port}: {exc.strerror or exc}"
                ) from None


def visual_shapes(source: str | Path, robot: Robot, package_dirs: PackageDirs = ()) -> list[LinkGeometry]:
    """The ``<visual>`` shapes of a URDF file (or text) on ``robot``'s links, meshes as their
    triangles (trimesh reads them, the ``mesh`` extra): what to draw for a robot read from it.
    Mesh files are found as :meth:`~qpik.Robot.from_urdf` finds them; the ones that cannot
    be loaded are left out, and one warning names them."""
    read = read_geometry(source, robot.frame_names, package_dirs, element="visual")
    if read.missing:
        warnings.warn(
            missing_message(read.missing, "visual", "drawn without them"), UserWarning, stacklevel=2
        )
    return list(read.shapes)
