"""Numeric kinematics: one compiled ``q -> (pose, Jacobian)`` evaluator per frame.

``Robot.fk`` and ``Robot.jacobian`` run these: the frame's symbolic pose and
Jacobian (:mod:`qpik.symbolic_chain`) compiled once, called through bound buffers
(:mod:`qpik.compiled`). Buffers belong to one thread at a time: another thread gets
its own evaluator from :meth:`FrameEvaluator.clone`, on the same compiled code.
"""

from __future__ import annotations

import casadi as ca

from qpik.compiled import CompiledFunction, dense_function
from qpik.symbolic_chain import SymbolicChain


class FrameEvaluator:
    """Compiled ``q -> (pose, jacobian, sum(q))`` for one frame, with bound buffers:
    write ``q`` in place, call ``trigger()``, read ``pose`` (4×4), ``jac`` (6×n) and
    ``q_sum`` (the sum of q: not finite iff some q is NaN or inf)."""

    def __init__(self, chain: SymbolicChain, frame: str, jit: bool) -> None:
        q = chain.q
        function = dense_function(
            f"kin_{frame}",
            [q],
            {"pose": chain.pose(frame), "jacobian": chain.jacobian(frame), "q_sum": ca.sum1(q)},
        )
        self._bind(CompiledFunction(function, jit=jit))

    def clone(self) -> FrameEvaluator:
        """An evaluator of the same compiled code with buffers of its own (for another thread)."""
        twin = object.__new__(FrameEvaluator)
        twin._bind(self.run.clone())
        return twin

    def _bind(self, run: CompiledFunction) -> None:
        self.run = run
        self.trigger = run.trigger
        self.q = self.run.inputs[0]
        self.pose = self.run.outputs["pose"]
        self.jac = self.run.outputs["jacobian"]
        self.q_sum = self.run.outputs["q_sum"]
