"""The UR5e follows a square with sharp corners under tight joint velocity and
acceleration limits: the per-step controller against the MPC, which previews the path.

The same scene runs as ``qpik demo --mpc``; see :mod:`qpik.mpc_demo`.
"""

from qpik.mpc_demo import report, run_square
from qpik.plotting import plot_square_runs

runs = run_square(laps=1.0)
print(report(runs))
print(f"plot saved to {plot_square_runs(runs, 'mpc-preview.png')}")
