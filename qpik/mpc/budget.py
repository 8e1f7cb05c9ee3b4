r"""A step's time budget: how long the next dense QP may run.

A dense QP's time is a setup, which cannot be interrupted (the least-distance form,
:mod:`qpik.mpc.least_distance`, and DAQP's copy of it), and then its iterations.
:class:`TimeBudget` keeps running estimates of both, measured on this machine from the
MPC's own solves, and gives the next QP what is left of the budget: an iteration limit
(what the estimates say fits) and DAQP's own clock as a backstop (it looks at it every
32 iterations; PIQP, which solves the stage form, :mod:`qpik.mpc.stage_form`, has no
clock and gets the iteration limit alone). Once the budget is spent, no QP starts. A QP
stopped by either limit has no solution (DAQP is a dual method: its iterates are not
feasible before the last), so the step falls back (:mod:`qpik.mpc.fallback`); DAQP's
working set carries over, so the next step's QP goes on from where this one stopped.
"""

from __future__ import annotations

import math
import time

TIME_MARGIN = 1e-3
"""s: the most a step is expected to run past its budget (DAQP reads its clock every 32
iterations, and the fallback and the repair run after the QP)."""

_RESERVE = 2e-4  # s kept inside the budget for the work after the QP
_LEAST = 1e-6  # s: the shortest solve asked of a backend (DAQP reads 0 as no limit)
_SMOOTHING = 0.2  # weight of the newest measurement in the running estimates
_RETRY = 10  # of the QPs whose setup would not fit, every this many starts all the same


class TimeBudget:
    """The running estimates of one MPC's dense QPs, and the current step's deadline."""

    def __init__(self) -> None:
        self.deadline = math.inf
        self.iterations: int | None = None
        self._skipped = 0  # QPs not started because their setup would not fit
        self.setup = 0.0  # s, a dense QP's setup (its wall time less the backend's solve)
        self.per_iteration = math.nan  # s, one iteration (the backend's solve time / iterations)

    def start(self, seconds: float | None, iterations: int | None) -> None:
        """A step of ``seconds`` (None: no limit) begins now, with at most ``iterations``
        per dense QP (None: what the time allows)."""
        self.deadline = math.inf if seconds is None else time.perf_counter() + seconds
        self.iterations = iterations

    @property
    def spent(self) -> bool:
        return time.perf_counter() >= self.deadline

    def limits(self) -> tuple[int | None, float | None] | None:
        """(iterations, seconds of the backend's solve) for the next dense QP, None for no
        limit of that kind; None when the budget is spent or cannot hold the QP's setup
        (but every :data:`_RETRY`-th such QP starts, so that the estimates follow the
        machine). A QP that starts gets at least one iteration, and its setup, which
        cannot be interrupted, may overrun the budget: the step's time then says so."""
        if self.deadline == math.inf:
            return self.iterations, None
        left = self.deadline - time.perf_counter() - _RESERVE
        if left <= 0.0:
            return None
        if left <= self.setup:
            self._skipped += 1
            if self._skipped % _RETRY:
                return None
        # before the first measurement the setup is unknown: half of what is left for it
        setup = left / 2 if math.isnan(self.per_iteration) else self.setup
        solving = max(left - setup, _LEAST)
        iterations = self.iterations
        if self.per_iteration > 0.0:  # (nan before the first measurement)
            fits = max(int(solving / self.per_iteration), 1)
            iterations = fits if iterations is None else min(iterations, fits)
        return iterations, solving

    def record(self, wall: float, solve_time: float, iterations: int) -> None:
        """A dense QP took ``wall`` s, of which the backend's solve ``solve_time`` s over
        ``iterations`` iterations."""
        if not solve_time > 0.0 or iterations < 1:  # a backend that does not time its solve
            return
        setup, each = max(wall - solve_time, 0.0), solve_time / iterations
        if math.isnan(self.per_iteration):
            self.setup, self.per_iteration = setup, each
        else:
            self.setup += _SMOOTHING * (setup - self.setup)
            self.per_iteration += _SMOOTHING * (each - self.per_iteration)
