"""Model predictive control over a short horizon: :class:`MPC` (see :mod:`qpik.mpc.mpc`)."""

from qpik.mpc.fallback import FALLBACKS
from qpik.mpc.mpc import METHODS, MPC, MPCInfo, Plan
from qpik.mpc.stage import PRIORITY_RATIO

__all__ = ["FALLBACKS", "METHODS", "MPC", "PRIORITY_RATIO", "MPCInfo", "Plan"]
