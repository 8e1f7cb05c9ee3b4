r"""A second opinion on a failed solve: do the constraints admit any x at all?

A backend that stops without a solution says why in its own words: DAQP and OSQP
detect infeasibility, but ProxQP may run out of iterations and quadprog or Clarabel
report "not found" on the same empty set. After such a failure the constraints alone
are put to DAQP, an exact active-set method, as

.. math:: \min_x \tfrac12 \|x\|^2 \quad\text{s.t. the same bounds and rows,}

whose infeasibility verdict is exact (its dual finds the contradiction), so the caller
can tell "no x exists" (:class:`~qpik.InfeasibleError`, with the suspects named) from
"the backend failed on a problem that has one" (:class:`~qpik.SolverError`).
"""

from __future__ import annotations

import numpy as np

from qpik.exceptions import InfeasibleError, QpikError
from qpik.solvers.base import QP


def admits_solution(qp: QP) -> bool | None:
    """True when some x satisfies qp's bounds, rows and equalities, False when none does,
    None when the check itself cannot tell."""
    from qpik.solvers.daqp_solver import DaqpSolver  # imported on a failure only

    n = qp.g.size
    probe = QP(np.eye(n), np.zeros(n), qp.lb, qp.ub, qp.C, qp.l, qp.u, qp.A, qp.b)
    checker = DaqpSolver()
    checker.second_opinion = False  # no check of the check
    try:
        checker.solve(probe)
    except InfeasibleError:
        return False
    except QpikError:
        return None
    return True
