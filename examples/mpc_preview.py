"""Notes §4.4.3, "thinking along these lines eventually leads you to model-predictive
control": the UR5e follows a square with sharp corners under tight joint velocity and
acceleration limits, the per-step controller against the MPC, which previews the path.

    python examples/mpc_preview.py [--quick] [--plot FILE]

The same scene runs as ``qpik demo --mpc``; see :mod:`qpik.demos.mpc`.
"""

from qpik.demos import gallery
from qpik.demos.mpc import report, run_square
from qpik.demos.plotting import plot_square_runs

args = gallery.arguments(__doc__, "mpc_preview")
runs = run_square(laps=0.5 if args.quick else 1.0)
print(report(runs))
if args.plot:
    print(f"plot saved to {plot_square_runs(runs, args.plot)}")
