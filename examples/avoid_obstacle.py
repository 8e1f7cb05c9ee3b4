"""Notes §4.4.3, "constraints that depend on q, not q̇, such as collision constraints":
the Panda reaches for targets behind a box, never closer to it (or to itself) than 1 cm;
for a target it does not reach, the report says whether a collision-free pose reaches it
(an IK solve under the same constraint) or not.

    python examples/avoid_obstacle.py [--quick] [--plot FILE]

The same scene runs as ``qpik demo --scene obstacle``; see :mod:`qpik.demos.obstacle`.
"""

from qpik.demos import gallery
from qpik.demos.obstacle import report, run_obstacle
from qpik.demos.plotting import plot_obstacle_run

args = gallery.arguments(__doc__, "avoid_obstacle")
run = run_obstacle(steps_per_target=150 if args.quick else 300)
print(report(run))
if args.plot:
    print(f"plot saved to {plot_obstacle_run(run, args.plot)}")
