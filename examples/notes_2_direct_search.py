"""Notes §2: direct numerical search, min_q ‖T_target − T(q)‖, "can work, but it often
doesn't"; the Jacobian methods of §3–4 do.

    python examples/notes_2_direct_search.py [--quick] [--plot FILE]

Random reachable poses of the Panda's hand (the tip poses of random configurations),
each solved from the same mid-range start, once as one descent run to its end (does the
method itself get there, and with how much work?) and once with up to 20 restarts from
random configurations. Direct search is ``solve_ik(method="direct")`` (scipy's L-BFGS-B
on the Frobenius norm, within the joint limits); the Jacobian method is the default
damped least squares. Measured as work, which does not depend on the machine: from one
start direct search gets there about as often (≈ 80 %), but takes about five times the
iterations, each a round trip through scipy, so that its wall time (printed too, for
the machine it runs on) is far longer and hard to bound: the notes' point for real time.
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
ATTEMPTS = {"one descent": False, "up to 20 restarts": 20}
for label, method in methods.items():
    for attempts, restarts in ATTEMPTS.items():  # no time limit: the same answers on any machine
        runs[label, attempts] = [
            qpik.solve_ik(robot, T, q0=start, method=method, restarts=restarts, timeout=None, seed=i)
            for i, T in enumerate(targets)
        ]

print(f"Panda, {count} random reachable poses, tolerance 1e-5 m and rad, start mid-range")
print(f"| {'method':<28} | {'attempts':<17} | success % | median it | median ms | max ms |")
print(f"|{'-' * 30}|{'-' * 19}|-----------|-----------|-----------|--------|")
for (label, attempts), results in runs.items():
    success = 100 * np.mean([r.success for r in results])
    times = 1e3 * np.array([r.time for r in results])
    iterations = np.median([r.iterations for r in results])
    print(
        f"| {label:<28} | {attempts:<17} | {success:>9.1f} | {iterations:>9.0f} | "
        f"{np.median(times):>9.3f} | {times.max():>6.1f} |"
    )
descent = {label: np.median([r.iterations for r in runs[label, "one descent"]]) for label in methods}
direct_label, dls_label = methods
print(f"one descent takes direct search {descent[direct_label] / descent[dls_label]:.1f}× the iterations")

fig, axes = gallery.figure(1, 2, 11, 4)
labels = list(methods)
for k, attempts in enumerate(ATTEMPTS):
    rates = [100 * np.mean([r.success for r in runs[label, attempts]]) for label in labels]
    bars = axes[0, 0].bar(np.arange(2) + 0.38 * k, rates, width=0.36, label=attempts)
    axes[0, 0].bar_label(bars, fmt="%.0f%%", fontsize=8)
axes[0, 0].set_xticks(np.arange(2) + 0.19, labels, fontsize=8)
axes[0, 0].set_ylabel("targets solved (%)")
axes[0, 0].set_ylim(0, 110)
axes[0, 0].legend(fontsize=8, loc="lower right")
most = max(r.iterations for label in labels for r in runs[label, "one descent"])
bins = np.arange(0, most + 5, 4)
for label in labels:
    iterations = [r.iterations for r in runs[label, "one descent"]]
    axes[0, 1].hist(iterations, bins=bins, alpha=0.6, label=label)
axes[0, 1].set_xlabel("iterations of one descent (damped least squares: at most 25)")
axes[0, 1].set_ylabel("targets")
axes[0, 1].legend(fontsize=8)
gallery.save(fig, "§2: direct search against a Jacobian method (Panda)", args.plot)
