r"""The constraints' terms at every stage of a horizon, read from each constraint's own build.

A constraint says what it does through its contract: :meth:`~qpik.constraints.Constraint.build`
gives bounds :math:`lb \le \dot q \le ub` and rows :math:`l \le C\dot q \le u` as functions
of ``(q, dt, qd_prev, parameters)`` (symbolic, staged through a compiled function, or
numeric). Over a horizon stage k has the state :math:`x_k`, the input :math:`u_k` and the
input before it :math:`u_{k-1}` (the last command at k = 0), so stage k's terms are the
build evaluated at :math:`(x_k, \Delta t, u_{k-1})`: the per-step controller's QP at every
stage. At k = 0 everything is known and the terms are exact; at k ≥ 1 they are read
along the plan :math:`(\bar x_k, \bar u_{k-1})`.

Bounds. Each joint's bound is split into the pieces it intersects (the operands of the
outer ``fmax`` of a lower bound, of the outer ``fmin`` of an upper one). Pieces of three
affine forms, whatever constraint wrote them, are solved exactly on every stage by the
horizon's own structure (:mod:`qpik.mpc.condensed`, :mod:`qpik.mpc.lq`):

- a constant (a rate limit :math:`|u_k| \le v`),
- :math:`\dot q_{prev,j} \pm c` (a rate-change limit :math:`|u_k - u_{k-1}| \le a\Delta t`),
- :math:`\min(0, (q_{lo} - q_j)/\Delta t)` and :math:`\max(0, (q_{hi} - q_j)/\Delta t)` (no
  overshoot of a position limit: :math:`q_{lo} \le x_{k+1} \le q_{hi}` on every state).

Every other piece (braking room, a custom bound) is linearised along the plan with its
own derivatives, :math:`u_{k,j} \ge p(\bar x_k, \bar u_{k-1}) + \partial_q p\,(x_k - \bar x_k)
+ \partial_{\dot q_{prev}} p\,(u_{k-1} - \bar u_{k-1})`, a row on the inputs.

Rows (symbolic, staged: collision distances) are evaluated along the plan,
:math:`l(\bar x_k, \bar u_{k-1}) \le C(\bar x_k) u_k \le u(\bar x_k, \bar u_{k-1})`, staged
rows too: their ``qd_prev`` is the input before the stage, as the contract says, never the
stage's own. A collision row's hard floor asks at most half a step's braking from
``qd_prev`` (:mod:`qpik.collision.screening`); read from the stage's own planned input
:math:`\bar u_k` it would be :math:`r^T\bar u_k + \beta\Delta t/2`, a floor that follows
the plan instead of bounding it: softened to it, each stage need only retreat half a
braking step from the last plan, the plan keeps closing in, and the commands it executes
speed up into the obstacle (the Panda's collision soak, 14 mm inside the margin). From
:math:`\bar u_{k-1}` it asks each stage to brake from the one before, which a plan can.
Numeric rows (python-fcl) hold on the first stage only.

:meth:`StageTerms.box` gives the exact bounds of one stage (all constraints
intersected); :meth:`StageTerms.repair` runs them forward over a plan, keeping each input
inside its stage's bounds at the states the plan reaches (one compiled call).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from qpik.assembly import (
    Built,
    StepHooks,
    SymbolicInputs,
    column,
    combined_bounds,
    general_rows,
    row_blocks,
    row_labels,
)
from qpik.compiled import CompiledFunction, dense_function
from qpik.constraints.base import Constraint, NumericRows, StagedRows
from qpik.parameters import Parametrized
from qpik.robot import Robot

_ORDER = ("symbolic", "staged", "numeric")  # the kinds of rows in a stage, in order


@dataclass
class JointStructure:
    """Per joint, what the horizon solves exactly: rates within ``v``, rate changes within
    ``a``·Δt, positions within [``lo``, ``hi``] (±inf where no piece bounds a joint)."""

    lo: np.ndarray
    hi: np.ndarray
    v: np.ndarray
    a: np.ndarray


@dataclass(frozen=True)
class Piece:
    """A bound piece solved by linearisation: joint ``joint``, ``lower`` (u ≥ value) or upper."""

    joint: int
    lower: bool
    expression: ca.SX


@dataclass
class _Recognised:
    structure: JointStructure
    pieces: list[Piece] = field(default_factory=list)


class StageTerms:
    """The terms of ``constraints`` on ``robot`` over ``N`` stages of ``dt`` (module
    docstring). After :meth:`evaluate`: ``pieces`` (values ``P`` (N, m), derivatives
    ``Pq``, ``Pp`` (N, m, n)), ``rows`` (``C`` (N, r, n), ``l``, ``u``, ``floor`` (N, r)),
    and the first stage's numeric rows in ``numeric_C``, ``numeric_l``, ``numeric_u``."""

    def __init__(self, robot: Robot, constraints: Sequence[Constraint], dt: float, N: int) -> None:
        self.n, self.N, self.dt, self.constraints = robot.n, N, dt, list(constraints)
        n = robot.n
        symbolic = SymbolicInputs(robot, self.constraints, self.constraints, prefix="c")
        q, step, previous = symbolic.q, symbolic.dt, symbolic.qd_prev
        self.owners: list[Parametrized] = symbolic.owners
        built = symbolic.rows(self.constraints)
        self.hard = [c.hard for c, rows in built if rows.lb is not None or rows.ub is not None]
        params = symbolic.parameters
        arguments = [q, step, previous, *params]
        found = _recognise(built, n, q, step, previous, params, dt)
        self.structure = found.structure
        self._bounds_function(built, arguments, n)
        self._pieces_function(found.pieces, arguments, q, previous, N, robot)
        self._rows_function(built, arguments, N, robot)
        self.hooks = StepHooks(self.constraints, self.constraints)
        self._blocks(built, robot)

    def _blocks(self, built: Built, robot: Robot) -> None:
        """The staged rows mapped over the stages, the first stage's numeric rows, and every
        row's name and relaxable flag in this stage's order (symbolic, staged, numeric)."""
        n, N, dt = self.n, self.N, self.dt
        blocks = row_blocks(built)
        self._staged = [
            _Staged(b.source.stage, N, dt, robot)
            for b in blocks
            if b.kind == "staged" and b.source.stage is not None
        ]
        self.numeric: list[tuple[NumericRows, int]] = []
        start = 0
        for b in blocks:
            if b.kind == "numeric" and b.source.numeric is not None:
                self.numeric.append((b.source.numeric, start))
                start += b.source.numeric.count
        self.numeric_C, self.numeric_l, self.numeric_u = (
            np.zeros((start, n)),
            np.zeros(start),
            np.zeros(start),
        )
        # the problem's names and relaxable mask, in this stage's order: the symbolic rows,
        # the staged ones, then the numeric ones (the first stage's)
        labels, relaxable = row_labels(built)
        order = np.concatenate(
            [np.arange(b.rows.start, b.rows.stop) for kind in _ORDER for b in blocks if b.kind == kind]
            + [np.zeros(0, dtype=np.intp)]
        ).astype(np.intp)
        self.labels = [labels[i] for i in order]
        self.relaxable = relaxable[order] if order.size else np.zeros(0, dtype=bool)

    # -- build ---------------------------------------------------------------------------------

    def _bounds_function(self, built: Built, arguments: list, n: int) -> None:
        bounds = combined_bounds(built, n)  # as the per-step problem intersects them
        lb, ub = bounds.lb, bounds.ub
        outputs = {"lb": lb, "ub": ub, "each_lb": bounds.each_lb, "each_ub": bounds.each_ub}
        self._box = CompiledFunction(
            dense_function(f"mpc_box_{n}", arguments, outputs),
            inputs=[None, None, None, *(o.bind() for o in self.owners)],
        )
        self._box_q, dt_in, self._box_prev = self._box.inputs[:3]
        dt_in[...] = self.dt
        # the forward repair: each input clipped into its stage's box at the state reached
        box = ca.Function("box", arguments, [lb, ub])
        N = self.N
        x0, p0 = ca.SX.sym("x0", n), ca.SX.sym("p0", n)
        x, p, U = x0, p0, ca.SX.sym("U", N * n)
        inputs, states = [], []
        for k in range(N):
            low, high = box(x, self.dt, p, *arguments[3:])
            p = ca.fmin(ca.fmax(U[k * n : (k + 1) * n], low), high)
            x = x + self.dt * p
            inputs.append(p)
            states.append(x)
        repair = dense_function(
            f"mpc_repair_{n}_{N}",
            [x0, p0, U, *arguments[3:]],
            {"U": ca.horzcat(*inputs).T, "X": ca.horzcat(*states).T},
        )
        self._repair = CompiledFunction(repair, inputs=[None, None, None, *(o.bind() for o in self.owners)])

    def _pieces_function(
        self, pieces: list[Piece], arguments: list, q: ca.SX, previous: ca.SX, N: int, robot: Robot
    ) -> None:
        n = self.n
        self.piece_joint = np.array([p.joint for p in pieces], dtype=np.intp)
        self.piece_lower = np.array([p.lower for p in pieces], dtype=bool)
        self.m = len(pieces)
        if not pieces:
            self._pieces = None
            return
        P = ca.vertcat(*(p.expression for p in pieces))
        outputs = {"P": P, "Pq": ca.jacobian(P, q), "Pp": ca.jacobian(P, previous)}
        function = dense_function(f"mpc_pieces_{n}_{self.m}", arguments, outputs)
        self._pieces = CompiledFunction(
            function, jit=robot.jit, repeat=N, inputs=[None, None, None, *(None for _ in self.owners)]
        )
        self._pieces.inputs[1][...] = self.dt

    def _rows_function(self, built: Built, arguments: list, N: int, robot: Robot) -> None:
        C, l, u = general_rows(built, self.n, placeholders=False)  # the symbolic rows alone
        self.symbolic_rows = int(C.shape[0])
        if not self.symbolic_rows:
            self._symbolic = None
            return
        outputs = {"C": C, "l": l, "u": u}
        function = dense_function(f"mpc_rows_{self.n}_{self.symbolic_rows}", arguments, outputs)
        self._symbolic = CompiledFunction(function, jit=robot.jit, repeat=N)
        self._symbolic.inputs[1][...] = self.dt

    @property
    def row_count(self) -> int:
        """Rows per stage: the symbolic ones, then the staged ones."""
        return self.symbolic_rows + sum(s.count for s in self._staged)

    # -- step ----------------------------------------------------------------------------------

    def prepare(self, q: np.ndarray) -> None:
        """The per-step hooks (obstacles advanced, numeric data written)."""
        self.hooks.run(q, self.dt)

    def box(
        self, q: np.ndarray, previous: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The exact bounds of one stage at state ``q`` after the input ``previous``: the
        intersection (lb, ub) and each bounding constraint's (n × constraints)."""
        self._box_q[...], self._box_prev[...] = q, previous
        self._box.trigger()
        out = self._box.outputs
        return out["lb"][:, 0], out["ub"][:, 0], out["each_lb"], out["each_ub"]

    def repair(
        self, q: np.ndarray, previous: np.ndarray, inputs: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``inputs`` (N, n) run forward from ``q`` after ``previous``, each clipped into its
        stage's exact bounds at the state reached: the inputs and the states (N+1, n)."""
        repair = self._repair
        repair.inputs[0][...], repair.inputs[1][...] = q, previous
        repair.inputs[2][...] = inputs.reshape(-1)
        repair.trigger()
        states = np.empty((self.N + 1, self.n))
        states[0], states[1:] = q, repair.outputs["X"]
        return repair.outputs["U"].copy(), states

    def evaluate(self, states: np.ndarray, inputs: np.ndarray, previous: np.ndarray) -> None:
        """Every stage's pieces and rows along the plan: stage k at ``states[k]`` after the
        input before it (``previous`` at k = 0)."""
        before = np.empty_like(inputs)
        before[0], before[1:] = previous, inputs[:-1]
        if self._pieces is not None:
            self._pieces.inputs[0][...] = states[: self.N]
            self._pieces.inputs[2][...] = before
            for rows, owner in zip(self._pieces.inputs[3:], self.owners, strict=True):
                rows[...] = owner.bind()
            self._pieces.trigger()
        if self._symbolic is not None:
            self._symbolic.inputs[0][...] = states[: self.N]
            self._symbolic.inputs[2][...] = before
            for rows, owner in zip(self._symbolic.inputs[3:], self.owners, strict=True):
                rows[...] = owner.bind()
            self._symbolic.trigger()
        for staged in self._staged:
            staged.evaluate(states[: self.N], before)

    def pieces(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pieces' values (N, m) and derivatives by q and by qd_prev (N, m, n)."""
        if self._pieces is None:
            empty = np.zeros((self.N, 0))
            return empty, np.zeros((self.N, 0, self.n)), np.zeros((self.N, 0, self.n))
        out = self._pieces.outputs
        return out["P"][:, :, 0], out["Pq"], out["Pp"]

    def rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every stage's rows: C (N, r, n), l, u and the hard floor of each l (N, r; NaN
        where l is hard throughout)."""
        parts = []
        if self._symbolic is not None:
            out = self._symbolic.outputs
            l = out["l"][:, :, 0]
            parts.append((out["C"], l, out["u"][:, :, 0], np.full_like(l, np.nan)))
        parts += [s.rows() for s in self._staged]
        if not parts:
            z = np.zeros((self.N, 0))
            return np.zeros((self.N, 0, self.n)), z, z, z
        return tuple(np.concatenate(x, axis=1) for x in zip(*parts, strict=True))  # type: ignore[return-value]

    def fill_numeric(self, q: np.ndarray, previous: np.ndarray) -> None:
        """The numeric rows at the first stage."""
        for rows, start in self.numeric:
            block = slice(start, start + rows.count)
            rows.fill(
                q, self.dt, previous, self.numeric_C[block], self.numeric_l[block], self.numeric_u[block]
            )


class _Staged:
    """One constraint's staged rows mapped over the stages."""

    def __init__(self, stage: StagedRows, N: int, dt: float, robot: Robot) -> None:
        self.owners = stage.owners
        self.count = stage.count
        self.compiled = CompiledFunction(stage.function, jit=robot.jit, repeat=N)
        self._q, dt_in, self._qd, *self._params = self.compiled.inputs
        dt_in[...] = dt
        out = self.compiled.outputs
        self._C, self._l, self._u = out["C"], out["l"][:, :, 0], out["u"][:, :, 0]
        self._floor = out["floor"][:, :, 0] if "floor" in out else None

    def evaluate(self, states: np.ndarray, before: np.ndarray) -> None:
        """The rows at ``states`` (N, n), each after its input in ``before`` (N, n)."""
        self._q[...], self._qd[...] = states, before
        for rows, owner in zip(self._params, self.owners, strict=True):
            rows[...] = owner.bind()
        self.compiled.trigger()

    def rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        floor = np.full_like(self._l, np.nan) if self._floor is None else self._floor
        return self._C, self._l, self._u, floor


def _split(e: ca.SX, conjunction: int) -> list[ca.SX]:
    """The operands of an expression's nested outer ``conjunction`` (fmax or fmin)."""
    if e.is_op(conjunction):
        return _split(e.dep(0), conjunction) + _split(e.dep(1), conjunction)
    return [e]


def _recognise(
    built: Built,
    n: int,
    q: ca.SX,
    step: ca.SX,
    previous: ca.SX,
    params: list[ca.SX],
    dt: float,
) -> _Recognised:
    """The joint structure among the bound pieces of every constraint, and the rest."""
    inf = np.inf
    structure = JointStructure(np.full(n, -inf), np.full(n, inf), np.full(n, inf), np.full(n, inf))
    v_lo, v_hi = np.full(n, -inf), np.full(n, inf)
    a_lo, a_hi = np.full(n, -inf), np.full(n, inf)
    variables = ca.vertcat(q, previous, *params)
    found = _Recognised(structure)
    for _, rows in built:
        for lower, bound in ((True, rows.lb), (False, rows.ub)):
            if bound is None:
                continue
            vector = column(bound, n, -inf if lower else inf)
            for j in range(n):
                for piece in _split(vector[j], ca.OP_FMAX if lower else ca.OP_FMIN):
                    kind, number = _classify(piece, j, lower, q, previous, variables, step, dt)
                    if kind == "rate":
                        if lower:
                            v_lo[j] = max(v_lo[j], number)
                        else:
                            v_hi[j] = min(v_hi[j], number)
                    elif kind == "change":
                        if lower:
                            a_lo[j] = max(a_lo[j], number)
                        else:
                            a_hi[j] = min(a_hi[j], number)
                    elif kind == "position":
                        if lower:
                            structure.lo[j] = max(structure.lo[j], number)
                        else:
                            structure.hi[j] = min(structure.hi[j], number)
                    elif kind == "piece":
                        found.pieces.append(Piece(j, lower, piece))
    # symmetric limits for the horizon's structure: the tighter side (a wider one is kept exactly
    # by the first stage's box and the repair)
    structure.v[...] = np.minimum(-v_lo, v_hi)
    structure.a[...] = np.minimum(-a_lo, a_hi) / dt
    return found


def _classify(
    piece: ca.SX, j: int, lower: bool, q: ca.SX, previous: ca.SX, variables: ca.SX, step: ca.SX, dt: float
) -> tuple[str, float]:
    """``("rate", v)``, ``("change", ±aΔt)``, ``("position", q_lim)``, ``("none", 0)`` for an
    infinite constant, or ``("piece", 0)``."""

    def number(x: ca.SX) -> float:
        return float(ca.Function("number", [step], [x])(dt))

    if not ca.depends_on(piece, variables):
        value = number(piece)
        return ("none", 0.0) if np.isinf(value) else ("rate", value)
    unit = np.zeros(q.numel())
    unit[j] = 1.0
    if _affine_in(piece, previous, variables) and not ca.depends_on(
        piece, ca.vertcat(q, variables[q.numel() + previous.numel() :])
    ):
        slope = np.array(ca.evalf(ca.substitute(ca.jacobian(piece, previous), step, dt))).ravel()
        if np.array_equal(slope, unit):
            offset = number(ca.substitute(piece, previous, ca.SX.zeros(previous.numel())))
            return "change", offset
    # no overshoot of a position limit: min(0, (lo - q_j)/dt) below, max(0, (hi - q_j)/dt) above
    if piece.is_op(ca.OP_FMIN if lower else ca.OP_FMAX):
        a, b = piece.dep(0), piece.dep(1)
        if a.is_zero() or b.is_zero():
            g = b if a.is_zero() else a
            if _affine_in(g, q, variables) and not ca.depends_on(g, variables[q.numel() :]):
                slope = np.array(ca.evalf(ca.substitute(ca.jacobian(g, q), step, dt))).ravel()
                if np.allclose(slope, -unit / dt, rtol=1e-12, atol=0.0):
                    limit = number(ca.substitute(g, q, ca.SX.zeros(q.numel()))) * dt
                    return "position", limit
    return "piece", 0.0


def _affine_in(e: ca.SX, x: ca.SX, variables: ca.SX) -> bool:
    """Whether e is affine in x with constant coefficients (none of the variables in them)."""
    return not ca.depends_on(ca.jacobian(e, x), variables)
