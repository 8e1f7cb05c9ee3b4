"""Named errors raised by qpik.

Every public function checks its input and raises one of these with a message
that names the bad argument and says what was expected. ``QpikError`` is the
common base, so ``except qpik.QpikError`` catches everything qpik raises on
purpose.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


class QpikError(Exception):
    """Base class of every error qpik raises on purpose."""


class InvalidInputError(QpikError, ValueError):
    """An argument has the wrong shape, a NaN or inf, or a value out of range."""


class FrameNotFoundError(QpikError, KeyError):
    """A frame name that the robot does not have; the message lists the known ones.

    Args:
        frame: the name asked for.
        known: the robot's frame names.

    Attributes:
        frame: the name asked for.
        known (tuple[str, ...]): the robot's frame names.
    """

    def __init__(self, frame: object, known: Iterable[str]) -> None:
        self.frame = frame
        self.known = tuple(known)
        super().__init__(f"unknown frame {frame!r}; known frames: {', '.join(self.known)}")

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0])


class InfeasibleError(QpikError):
    """The constraints admit no joint velocity; ``conflicts`` names the rows that clash.

    Args:
        message: what failed.
        conflicts: the constraints, joints or rows involved.

    Attributes:
        conflicts (tuple[str, ...]): the constraints, joints or rows involved.
    """

    def __init__(self, message: str, conflicts: Iterable[str] = ()) -> None:
        self.conflicts = tuple(conflicts)
        super().__init__(message)


class SolverError(QpikError):
    """A QP backend failed for a reason other than infeasibility."""


class ConcurrentUseError(QpikError, RuntimeError):
    """A controller (or MPC) was asked to step while another thread's step on it was still
    running. A controller holds one problem's buffers and one backend workspace: give each
    thread its own, or serialise the calls (a ``threading.Lock`` around ``step``)."""


class ExportError(QpikError):
    """A controller that :func:`qpik.export` cannot write as a standalone library (a part
    that runs only in Python, such as python-fcl rows or a ``qpsolvers:`` backend); the
    message names it."""


class CacheWarning(UserWarning):
    """The disk cache of compiled code could not be used as it is: a damaged artefact was
    rebuilt, an unwritable folder replaced by a private one, or code runs in CasADi's
    virtual machine instead (slower, never wrong). Each cause is said once per process."""


class BatchError(QpikError):
    """An IK batch lost workers twice (a chunk's worker died, and again on a fresh pool):
    ``unsolved`` holds the indices of the targets left unsolved, ``results`` the whole
    :class:`~qpik.ik.BatchResult` with the solved rows filled in (the others NaN and
    not successful).

    Args:
        message: what was lost.
        unsolved: the indices of the targets left unsolved.
        results: the batch's :class:`~qpik.ik.BatchResult`.

    Attributes:
        unsolved: the indices of the targets left unsolved, shape ``(k,)``.
        results (BatchResult): the solved rows filled in.
    """

    def __init__(self, message: str, unsolved: Any, results: Any) -> None:
        super().__init__(message)
        self.unsolved = unsolved
        self.results = results
