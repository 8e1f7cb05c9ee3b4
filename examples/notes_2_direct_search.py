"""Notes §2: direct numerical search, min_q ‖T_target − T(q)‖, "can work, but it often
doesn't"; the Jacobian methods of §3–4 do.

    python examples/notes_2_direct_search.py [--quick] [--plot FILE]

Random reachable poses of the Panda's hand (the tip poses of random configurations),
each solved from the same mid-range start, once as one descent run to its end (does the
method itself get there, and how long does it take?) and once with restarts within the
TRAC-IK protocol's 5 ms.
Direct search is ``solve_ik(method="direct")`` (scipy's L-BFGS-B on the Frobenius norm,
within the joint limits); the Jacobian method is the default damped least squares.
Measured here: from one start direct search gets there about as often (≈ 80 %), but
takes ~150× longer, and how long is hard to bound (the notes' point for real time):
within the 5 ms budget it solves about half the poses, damped least squares 99.5 %.
"""

import numpy as np

import qpik
from qpik.demos import gallery

args = gallery.arguments(__doc__, "notes_2_direct_search")
robot = qpik.robots.panda()
rng = np.random.default_rng(0)
count = 20 if args.quick else 200
targets = [robot.fk(rng.uniform(robot.q_min, robot.q_max)) for _ in range(count)]
start = 0.5 * (robot.q_min + robot.q_max)
methods = {"direct search (§2)": "direct", "damped least squares (§4.3)": "dls"}
runs = {}
for label, method in methods.items():
    qpik.solve_ik(robot, targets[0], q0=start, method=method)  # compiled once, not timed
    for restarts in (False, True):
        budget = 5e-3 if restarts else None  # one descent runs to its end, however long
        results = [
            qpik.solve_ik(robot, T, q0=start, method=method, restarts=restarts, timeout=budget, seed=i)
            for i, T in enumerate(targets)
        ]
        runs[label, restarts] = results

print(f"Panda, {count} random reachable poses, tolerance 1e-5 m and rad, start mid-range")
print(f"| {'method':<28} | {'attempts':<20} | success % | median ms | max ms | median it |")
print(f"|{'-' * 30}|{'-' * 22}|-----------|-----------|--------|-----------|")
for (label, restarts), results in runs.items():
    success = 100 * np.mean([r.success for r in results])
    times = 1e3 * np.array([r.time for r in results])
    iterations = np.median([r.iterations for r in results])
    attempts = "restarts within 5 ms" if restarts else "one descent"
    print(
        f"| {label:<28} | {attempts:<20} | {success:>9.1f} | {np.median(times):>9.3f} | "
        f"{times.max():>6.1f} | {iterations:>9.0f} |"
    )

fig, axes = gallery.figure(1, 2, 11, 4)
labels = list(methods)
for k, restarts in enumerate((False, True)):
    rates = [100 * np.mean([r.success for r in runs[label, restarts]]) for label in labels]
    label = "restarts within 5 ms" if restarts else "one descent"
    bars = axes[0, 0].bar(np.arange(2) + 0.38 * k, rates, width=0.36, label=label)
    axes[0, 0].bar_label(bars, fmt="%.0f%%", fontsize=8)
axes[0, 0].set_xticks(np.arange(2) + 0.19, labels, fontsize=8)
axes[0, 0].set_ylabel("targets solved (%)")
axes[0, 0].set_ylim(0, 110)
axes[0, 0].legend(fontsize=8, loc="lower right")
bins = np.logspace(-2, 1.5, 50)
for label in labels:
    times = [1e3 * r.time for r in runs[label, False]]
    axes[0, 1].hist(times, bins=bins, alpha=0.6, label=label)
axes[0, 1].axvline(5.0, color="k", ls="--", lw=0.8, label="the 5 ms budget")
axes[0, 1].set_xscale("log")
axes[0, 1].set_xlabel("time of one descent (ms)")
axes[0, 1].set_ylabel("targets")
axes[0, 1].legend(fontsize=8)
gallery.save(fig, "§2: direct search against a Jacobian method (Panda)", args.plot)
