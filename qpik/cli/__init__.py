"""The ``qpik`` command: ``qpik robots`` lists the built-in arms, ``qpik info ROBOT``
reports on one (or on a URDF), ``qpik demo`` runs the demos, ``qpik ik`` solves IK,
``qpik view`` opens the live 3D viewer.

Wherever a URDF (or ``.xacro``) file is accepted, ``--tip LINK`` ends its chain. ``info``
and ``view`` read the collision meshes, and ``--package-dir DIR`` (repeatable) is where
their ``package://`` files are looked for first (then ``ROS_PACKAGE_PATH``,
``AMENT_PREFIX_PATH`` and the file's own folders, as :meth:`qpik.Robot.from_urdf` does);
``ik`` and ``demo`` read the kinematics only, and say so when given ``--package-dir``.

As a person uses it: every bad argument or error is one line on stderr in the command's
own words, with exit status 2, never a traceback (``QPIK_DEBUG=1`` shows one for an
error qpik did not expect); numbers must be finite; an option either works or the
command says that it does not apply; a warning (a mesh that could not be loaded) is one
line on stderr too, and the command goes on. A closed pipe (``qpik demo | head -3``)
ends the command quietly (status 141, as for SIGPIPE), and so does Ctrl-C (status 130;
``qpik view`` stops with status 0, since Ctrl-C is how it ends)."""

from __future__ import annotations

import argparse
import contextlib
import inspect
import math
import os
import re
import signal
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

import qpik
from qpik.cli import commands
from qpik.cli.commands import ROBOTS, UsageError
from qpik.ik.solve import MAX_RESTARTS

_CLOSED_PIPE = 128 + getattr(signal, "SIGPIPE", 13)  # the status of a command SIGPIPE ends
_INTERRUPTED = 128 + signal.SIGINT


# solve_ik's own default time limit, which `qpik ik` keeps unless --timeout says otherwise
_SOLVE_IK_TIMEOUT = inspect.signature(qpik.solve_ik).parameters["timeout"].default
_ROBOT_HELP = f"a built-in robot ({ROBOTS}) or a URDF file"

_EXAMPLES = """examples:
  qpik robots                                  the built-in arms
  qpik info panda --q 0 -0.8 0 -2.4 0 1.6 0.8  limits, pose, manipulability at q
  qpik info my_arm.urdf --tip tool0            the same for a URDF
  qpik info ur10.urdf --package-dir ~/ws/src   its package:// meshes looked for there first
  qpik demo --robot iiwa14 --solver osqp       the circle demo on another arm and backend
  qpik demo --scene obstacle                   the Panda reaching around a box
  qpik demo --mpc                              per-step controller against the MPC
  qpik ik ur5e --xyz 0.4 0.1 0.3 --rpy 3.14 0 0
  qpik view panda --obstacle                   open http://127.0.0.1:8080 and drag the target
"""


# -- arguments -------------------------------------------------------------------------------


def _finite(text: str) -> float:
    """An argument that is a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _positive_seconds(text: str) -> float:
    value = _finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def _seconds_or_none(text: str) -> float | None:
    """An argument that is a time > 0 in seconds, or ``none`` (no time limit)."""
    return None if text.lower() == "none" else _positive_seconds(text)


def _whole_number(text: str, least: int) -> int:
    """An argument that is a whole number >= ``least``."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"must be >= {least}, got {value}")
    return value


def _count(text: str) -> int:
    """An argument that is a whole number >= 1."""
    return _whole_number(text, 1)


def _restart_count(text: str) -> int:
    """An argument that is a whole number >= 0."""
    return _whole_number(text, 0)


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"a port is 0-65535 (0: any free one), got {value}")
    return value


class _Parser(argparse.ArgumentParser):
    """argparse, with its errors as one line (and exit status 2)."""

    def error(self, message: str) -> NoReturn:
        text = message
        found = re.match(r"argument ([^:]+): (.*)", message, re.DOTALL)
        if found:  # "argument --steps: must be >= 1" reads "--steps must be >= 1"
            option, rest = found.groups()
            text = f"{option} {rest}" if rest.startswith("must") else f"{option}: {rest}"
        print(f"qpik: {_one_line(text)} (see {self.prog} --help)", file=sys.stderr)
        self.exit(2)


def _urdf_options(command: argparse.ArgumentParser, meshes: bool) -> None:
    """``--tip`` and ``--package-dir`` (hidden where the command reads no meshes: it says so
    when given one)."""
    command.add_argument("--tip", metavar="LINK", help="for a URDF: the link that ends the chain")
    command.add_argument(
        "--package-dir",
        action="append",
        metavar="DIR",
        help="for a URDF: a folder holding (or being) the packages its package:// meshes name; "
        "repeatable, searched before ROS_PACKAGE_PATH, AMENT_PREFIX_PATH and the file's folders"
        if meshes
        else argparse.SUPPRESS,
    )


def _parser() -> argparse.ArgumentParser:
    """The command line: each command's options from its own function below."""
    parser = _Parser(
        prog="qpik",
        description="qpik: constrained-QP motion control for robot arms",
        epilog=_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    commands.add_parser("robots", help="list the built-in robots")
    _info_options(
        commands.add_parser("info", help="report on a robot: DH table, limits, pose, manipulability")
    )
    _demo_options(
        commands.add_parser("demo", help="an arm tracks a circle under joint limits (or avoids a box)")
    )
    _view_options(
        commands.add_parser("view", help="a live 3D view in the browser: drag the target, the arm follows")
    )
    _ik_options(
        commands.add_parser("ik", help="joint values that put the tip at a position (and orientation)")
    )
    return parser


def _info_options(info: argparse.ArgumentParser) -> None:
    info.add_argument("robot", nargs="?", default="ur5e", help=_ROBOT_HELP + " (default ur5e)")
    _urdf_options(info, meshes=True)
    info.add_argument("--q", type=_finite, nargs="+", help="joint values (rad or m); default neutral")


def _demo_options(demo: argparse.ArgumentParser) -> None:
    demo.add_argument("--scene", choices=("circle", "obstacle"), help="circle (default) or obstacle")
    demo.add_argument(
        "--mpc", action="store_true", help="the UR5e on a square: per-step controller against the MPC"
    )
    demo.add_argument("--robot", help=_ROBOT_HELP + "; the circle scene only (default ur5e)")
    _urdf_options(demo, meshes=False)
    demo.add_argument(
        "--solver",
        help="the circle's backend (default daqp) or the MPC's (default qpoases): daqp, proxsuite, "
        "osqp, qpoases or qpsolvers:<name>",
    )
    demo.add_argument(
        "--steps", type=_count, help="control steps (default: 1000 circle, 1200 obstacle, 320 MPC)"
    )
    demo.add_argument("--plot", default="qpik-demo.png", help="where to save the plot ('' for none)")


def _view_options(view: argparse.ArgumentParser) -> None:
    view.add_argument("robot", nargs="?", default="panda", help=_ROBOT_HELP + " (default panda)")
    _urdf_options(view, meshes=True)
    view.add_argument(
        "--port",
        type=_port,
        default=8080,
        help="the page is http://127.0.0.1:PORT (default 8080; 0: any free)",
    )
    view.add_argument("--obstacle", action="store_true", help="a box in front of the arm, kept 1 cm away")
    view.add_argument(
        "--seconds", type=_positive_seconds, default=None, help="stop after this long (default: Ctrl-C)"
    )


def _ik_options(ik: argparse.ArgumentParser) -> None:
    ik.add_argument("robot", help=_ROBOT_HELP)
    _urdf_options(ik, meshes=False)
    ik.add_argument(
        "--xyz", type=_finite, nargs=3, required=True, metavar=("X", "Y", "Z"), help="position (m)"
    )
    ik.add_argument(
        "--rpy",
        type=_finite,
        nargs=3,
        metavar=("R", "P", "Y"),
        help="roll, pitch, yaw (rad); none: position only",
    )
    ik.add_argument("--method", default="dls", choices=qpik.ik.METHODS)
    ik.add_argument("--frame", default=None, help="the frame to place (default the tip)")
    ik.add_argument(
        "--timeout",
        type=_seconds_or_none,
        default=_SOLVE_IK_TIMEOUT,
        metavar="SECONDS",
        help=f"the time for all attempts (s), or none: no clock (default {_SOLVE_IK_TIMEOUT}, solve_ik's)",
    )
    ik.add_argument(
        "--restarts",
        type=_restart_count,
        default=None,
        metavar="N",
        help="at most N restarts from random configurations (default: until the timeout, or "
        f"{MAX_RESTARTS} with --timeout none); with --timeout none the result does not "
        "depend on the machine's speed",
    )


# -- running ----------------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command and return its exit status (see the module docstring)."""
    try:
        return _main(argv)
    except BrokenPipeError:  # the reader went away (qpik demo | head -3): end quietly
        _discard_stdout()
        return _CLOSED_PIPE
    except KeyboardInterrupt:
        return _INTERRUPTED


def _main(argv: Sequence[str] | None) -> int:
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help (0), or a bad argument already said in one line (2)
        return exc.code if isinstance(exc.code, int) else 2
    with warnings.catch_warnings():
        warnings.showwarning = _warning_line
        try:
            status = _COMMANDS[args.command](args)
            sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
            return status
        except (UsageError, qpik.QpikError) as exc:
            _say(_in_cli_words(str(exc)))
        except BrokenPipeError:
            raise
        except OSError as exc:  # a file that cannot be read, say
            _say(f"{exc.strerror or exc}" + (f": {exc.filename}" if exc.filename else ""))
        except Exception as exc:
            if os.environ.get("QPIK_DEBUG"):
                raise
            _say(f"unexpected {type(exc).__name__}: {exc} (QPIK_DEBUG=1 shows where it happened)")
    return 2


def _say(message: str) -> None:
    print(f"qpik: {_one_line(message)}", file=sys.stderr)


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _warning_line(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    """A warning as one line on stderr (in place of Python's two, with a source line)."""
    print(f"qpik: warning: {_one_line(_in_cli_words(str(message)))}", file=sys.stderr)


# what the library says in Python's words, in the command's
_CLI_WORDS = (
    (re.compile(r"pass tip=\S*"), "pass --tip LINK"),
    (
        re.compile(
            r"pass package_dirs=\[the folder that holds ([^\]]*)\] \(on the command line --package-dir DIR\)"
        ),
        r"pass --package-dir DIR (the folder that holds \1)",
    ),
    (re.compile(r"load it with package_dirs \(command line: --package-dir DIR\)"), "pass --package-dir DIR"),
    (
        re.compile(r", or give the links shapes \(robot\.clear_geometry\(\), then robot\.attach\(\.\.\.\)\)"),
        "",
    ),
)


def _in_cli_words(message: str) -> str:
    for pattern, words in _CLI_WORDS:
        message = pattern.sub(words, message)
    return message


def _discard_stdout() -> None:
    """Send what is left for stdout nowhere, so that the interpreter's exit does not fail
    on the closed pipe again."""
    with contextlib.suppress(OSError, ValueError):  # (no file descriptor: stdout captured)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


_COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "robots": commands.robots,
    "info": commands.info,
    "demo": commands.demo,
    "ik": commands.ik,
    "view": commands.view,
}
