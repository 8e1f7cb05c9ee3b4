"""The Panda reaches for targets behind a box, never closer to it (or to itself) than 1 cm.

The same scene runs as ``qpik demo --scene obstacle``; see :mod:`qpik.obstacle_demo`.
"""

from qpik.obstacle_demo import report, run_obstacle
from qpik.plotting import plot_obstacle_run

run = run_obstacle()
print(report(run))
print(f"plot saved to {plot_obstacle_run(run, 'avoid-obstacle.png')}")
