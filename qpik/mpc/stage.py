r"""The tasks' terms at one stage of the horizon, compiled once, evaluated at every stage.

At stage k of a plan (state :math:`x_k`, input :math:`u_k`) every task with an error
contributes the state cost :math:`\tfrac12\, s\, e(x_k)^T W e(x_k)` and every rate task
(:class:`~qpik.tasks.RateTask`: damping, …) the input cost
:math:`\tfrac12\, s\,\|W^{1/2}(A(x_k) u_k - b(x_k))\|^2`; the regularisation adds
:math:`\tfrac12\varepsilon\|u_k\|^2`. The error tasks' Levenberg–Marquardt damping (like
their gain) belongs to the per-step controller, which takes one step towards a target
it cannot see beyond; a plan over the horizon has no use for it. Here :math:`s = r^{p}`
for a task at the p-th priority level counted from the top (:data:`PRIORITY_RATIO`
:math:`r`): a horizon has no strict hierarchy, so levels become weight ratios.

For the Gauss–Newton QP the compiled stage function returns, at :math:`x_k`,

.. math::
   M = \sum s A^T W A,\quad v = \sum s A^T W e,\quad c = \tfrac12\sum s\, e^T W e,\quad
   R = \sum_{rate} s A^T W A,\quad r = \sum_{rate} s A^T W b

with :math:`A = -\partial e/\partial q` from each task (exact where the task gives it), so
that :math:`\tfrac12 s\,e(x)^T W e(x) \approx c - v^T\delta + \tfrac12\delta^T M \delta` for
:math:`x = x_k + \delta`. The function is the same for any horizon: compiled once (and
cached on disk), it is mapped over the N + 1 stages.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca

from qpik.assembly import SymbolicInputs
from qpik.compiled import CompiledFunction, dense_function
from qpik.robot import Robot
from qpik.tasks.base import RateTask, Task, TaskObjective

PRIORITY_RATIO = 1e-4
"""Weight ratio between consecutive priority levels inside a horizon."""


class StageModel:
    """The stage terms of the module docstring for ``tasks`` on ``robot``, evaluated at
    ``stages`` states per call.

    Inputs (rows = stages): ``q`` (stages, n), ``qd_prev`` (stages, n: the input before
    each stage's), ``scale`` (stages, 1: the weight of the stage's state terms in the LQ
    outputs) and per parameter owner ``params[i]`` (stages, its parameter count), which
    the caller fills (the owner's live values, or a previewed target). Outputs:
    ``M`` (stages, n, n), ``v``, ``r`` (stages, n), ``cost``, ``damping`` (stages),
    ``R`` (stages, n, n) and ``errors`` (stages, tasks with an error: the norm of each);
    for the LQ form, ``Qx`` = scale·M, ``qx`` = −scale·(M q + v), ``D`` = R + damping·I and
    ``offset`` = c + ½ qᵀMq + vᵀq (the state cost's constant around q).
    ``symbolic`` is the same stage as an SX function of (q, u, dt, qd_prev, params…)
    → (state cost, input cost), for the full NLP.
    """

    def __init__(
        self, robot: Robot, tasks: Sequence[Task], dt: float, stages: int, regularization: float
    ) -> None:
        n = robot.n
        symbolic = SymbolicInputs(robot, tasks)
        q, step, qd_prev, u = symbolic.q, symbolic.dt, symbolic.qd_prev, ca.SX.sym("u", n)
        self.owners = symbolic.owners
        levels = sorted({t.priority for t in tasks})
        terms: list[tuple[float, TaskObjective]] = [
            (PRIORITY_RATIO ** levels.index(t.priority), objective)
            for t, objective in zip(tasks, symbolic.objectives(tasks), strict=True)
        ]
        sums = _StageSums.of(terms, n, u, regularization)
        M, v, cost, damping = sums.M, sums.v, sums.cost, sums.damping
        scale = ca.SX.sym("scale")
        inputs = [q, step, qd_prev, scale, *symbolic.parameters]
        outputs = {
            "M": M,
            "v": v,
            "cost": cost,
            "damping": damping,
            "R": sums.R,
            "r": sums.r,
            "errors": ca.vertcat(*sums.errors) if sums.errors else ca.SX.zeros(1),
            # the same terms on the states, for the LQ form (qpik.mpc.lq)
            "Qx": scale * M,
            "qx": -scale * (M @ q + v),
            "D": sums.R + damping * ca.SX.eye(n),
            "offset": cost + ca.dot(0.5 * (M @ q) + v, q),
        }
        self.error_tasks = [t for t in tasks if not isinstance(t, RateTask)]
        function = dense_function(f"mpc_stage_{robot.name}", inputs, outputs)
        self.compiled = CompiledFunction(function, jit=robot.jit, repeat=stages)
        self.q, dt_in, self.qd_prev, self.scale, *self.params = self.compiled.inputs
        dt_in[...] = dt
        out = self.compiled.outputs
        self.M, self.R, self.Qx, self.D = out["M"], out["R"], out["Qx"], out["D"]
        self.v, self.r, self.errors = out["v"][:, :, 0], out["r"][:, :, 0], out["errors"][:, :, 0]
        self.qx = out["qx"][:, :, 0]
        self.cost, self.damping, self.offset = (
            out["cost"][:, 0, 0],
            out["damping"][:, 0, 0],
            out["offset"][:, 0, 0],
        )
        self.trigger = self.compiled.trigger
        self.symbolic = ca.Function("stage_cost", [q, u, step, qd_prev, *inputs[4:]], [cost, sums.input_cost])

    def fill_parameters(self) -> None:
        """Every stage reads each owner's live parameter values."""
        for owner, rows in zip(self.owners, self.params, strict=True):
            rows[...] = owner.bind()


@dataclass
class _StageSums:
    """The sums of the module docstring over a stage's weighted task terms: the state
    terms ``M``, ``v``, ``cost`` and each error's norm (``errors``), the rate tasks' ``R``,
    ``r``, the input cost (with the regularisation on u) and the input damping."""

    M: ca.SX
    v: ca.SX
    cost: ca.SX
    errors: list[ca.SX]
    R: ca.SX
    r: ca.SX
    input_cost: ca.SX
    damping: ca.SX

    @classmethod
    def of(
        cls, terms: list[tuple[float, TaskObjective]], n: int, u: ca.SX, regularization: float
    ) -> _StageSums:
        """The sums over ``terms`` (each with its level's scale s) at the stage's input u."""
        sums = cls(
            ca.SX.zeros(n, n),
            ca.SX.zeros(n),
            ca.SX(0.0),
            [],
            ca.SX.zeros(n, n),
            ca.SX.zeros(n),
            ca.SX(0.0),
            ca.SX(regularization),
        )
        for s, term in terms:
            if term.error is None:  # a rate task: its rows apply to the stage's input
                AtWA, AtWb = term.normal_terms(term.b)
                sums.R += s * AtWA
                sums.r += s * AtWb
                residual = term.A @ u - term.b
                sums.input_cost += 0.5 * s * ca.dot(term.weight * residual, residual)
            else:
                AtWA, AtWe = term.normal_terms(term.error)
                sums.M += s * AtWA
                sums.v += s * AtWe
                sums.cost += 0.5 * s * ca.dot(term.weight * term.error, term.error)
                sums.errors.append(ca.norm_2(term.error))
        sums.input_cost += 0.5 * sums.damping * ca.dot(u, u)
        return sums
