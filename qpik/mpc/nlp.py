r"""The horizon as the full nonlinear program, solved by ipopt: the MPC's reference.

Decision variables are the inputs U (the states are :math:`x_k = q_0 + \Delta t\sum_{i<k}
u_i`), the objective is the exact stage costs of :mod:`qpik.mpc.stage` (no
linearisation), in the per-step controller's units,

.. math:: \sum_{k=1}^N \frac{\beta_k}{\Delta t^2}\,\text{state}(x_k)
          + \sum_{k=0}^{N-1} \text{input}(x_k, u_k),

and the constraints are the linear rows and bounds of the condensed QP
(:mod:`qpik.mpc.condensed`), read from it at every solve. Built once in SX, with
the current state, previous command and every stage's parameters as parameters of
the NLP; warm-started from the shifted plan.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from qpik.exceptions import InfeasibleError, SolverError
from qpik.mpc.condensed import CondensedQP
from qpik.mpc.stage import StageModel

_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


class HorizonNLP:
    """ipopt on the horizon of ``stage`` and ``condensed`` (see the module docstring)."""

    def __init__(self, stage: StageModel, condensed: CondensedQP, tolerance: float = 1e-12) -> None:
        n, N, dt = condensed.n, condensed.N, condensed.dt
        U = ca.SX.sym("U", N * n)
        q0, previous = ca.SX.sym("q0", n), ca.SX.sym("qd_prev", n)
        params = [ca.SX.sym(f"p{i}", rows.shape[1], N + 1) for i, rows in enumerate(stage.params)]
        u = [U[k * n : (k + 1) * n] for k in range(N)]
        x = [q0]
        for k in range(N):
            x.append(x[-1] + dt * u[k])
        objective = ca.SX(0.0)
        for k in range(N + 1):
            before = previous if k == 0 else u[k - 1]
            state, inputs = stage.symbolic(
                x[k], u[k] if k < N else ca.SX.zeros(n), dt, before, *(p[:, k] for p in params)
            )
            if k > 0:
                objective += condensed.beta[k - 1] * state / dt**2
            if k < N:
                objective += inputs
        C = ca.DM(condensed.qp.C)
        p = ca.vertcat(q0, previous, *(ca.vec(x) for x in params))
        self.solver = ca.nlpsol(
            "horizon",
            "ipopt",
            {"x": U, "p": p, "f": objective, "g": C @ U},
            {
                "ipopt.print_level": 0,
                "print_time": False,
                "ipopt.sb": "yes",
                "ipopt.tol": tolerance,
                "ipopt.bound_relax_factor": 0.0,  # bounds exactly, as the QP methods hold them
                "error_on_fail": False,
            },
        )
        self.stage, self.condensed = stage, condensed
        self.status = "not run"
        self.iterations = 0
        self.cost = float("nan")

    def solve(self, q0: np.ndarray, qd_prev: np.ndarray, start: np.ndarray) -> np.ndarray:
        """The optimal inputs (N, n) from ``start`` (N, n), for the stage parameters the
        stage model's inputs hold and the bounds the condensed QP holds."""
        qp = self.condensed.qp
        p = np.concatenate([q0, qd_prev, *(rows.reshape(-1) for rows in self.stage.params)])
        result = self.solver(x0=start.reshape(-1), p=p, lbx=qp.lb, ubx=qp.ub, lbg=qp.l, ubg=qp.u)
        stats = self.solver.stats()
        self.status, self.iterations = str(stats["return_status"]), int(stats["iter_count"])
        if self.status == "Infeasible_Problem_Detected":
            raise InfeasibleError("ipopt reports the horizon infeasible")
        if self.status not in _SUCCESS:
            raise SolverError(f"ipopt reports {self.status}")
        self.cost = float(result["f"]) * self.condensed.dt**2
        return np.array(result["x"]).reshape(start.shape)
