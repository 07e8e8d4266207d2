#!/usr/bin/python3
"""Rolls against steel fraction at F = 6, Gamma = 50, A = 1 d (bi-parabola matched in
acceleration), from a settled bed at fixed Gamma (docs/fidelity.md sections 20.1, 21.1) and
after the study's up-sweep Gamma = 9 -> 50 at 2 and 1 Hz/s (section 22.2), beside the study's 6 / 4 / 2.

Docs figure only (python3-matplotlib). Each list is one run: `shakelab patterns`' roll count in
each of its 12-period windows of rendered frames (bench/label_windows.sh, 2000 frames/s), typed
in from the windows' tables; 0 = no rolls (every such window here is `LS` or `LS+Cluster`).
  fixed Gamma: windows at 3 100, 3 200, ..., 4 000 periods (10 and 15 %: to 5 000);
  up-sweep:    windows at 3 600, ..., 4 000 and 4 200, ..., 5 000 periods (the sweep reaches
               Gamma = 50 after ~2 550 periods).
Fixed Gamma at 10 % leaves out seed 1 (six rolls to ~3 900 periods, then `LS`; its windows were
not tabulated per window).

Run:  /usr/bin/python3 docs/fidelity_rolls_sweep_plot.py  -> docs/images/fidelity_rolls_sweep.png
"""
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

# steel % -> runs (seeds 1, 2, ... in order) -> roll count per window
FIXED = {
    1: [[6] * 10, [4] * 10, [4] * 10, [2] * 10, [4, 6, 6, 4, 4, 6, 6, 6, 6, 4]],
    2: [[6] + [4] * 9, [4] * 10, [2] * 10, [4] * 10, [4] * 10],
    3: [[4] * 10, [4] * 8 + [2, 2]],
    5: [[4] * 10, [4] * 10, [4] * 10, [2] * 8 + [4, 4], [4] * 10],
    10: [[0] * 20, [0] * 20],
    15: [[0] * 20, [0] * 20],
}
SWEEP = {
    1: [[6] + [4] * 9, [4] * 10, [4, 4, 4, 2, 2, 4, 4, 4, 2, 2], [6, 6, 6] + [4] * 7, [0] * 5 + [2] * 5],
    2: [[0, 0, 6, 6, 6, 6, 6, 6, 4, 4], [0] + [4] * 9, [4, 4, 4, 4, 2, 4, 4, 4, 4, 4], [0, 0, 4, 2, 2, 4, 2, 2, 2, 2],
        [0] * 6 + [2] * 4],
    3: [[0] * 8 + [4, 4], [0] * 10, [0] * 9 + [4]],
    5: [[0] * 8 + [6, 0], [0] * 10, [0] * 10, [0, 0] + [4] * 8, [0] * 10],
    10: [[0] * 5],
}
# the same up-sweep at 1 Hz/s (Gamma = 50 after ~5 100 periods): windows at 6 300, 6 500, ..., 7 500
SLOW = {
    1: [[0] * 4 + [4, 4, 2], [0] * 7, [4] * 7, [0] * 4 + [4] * 3, [0] + [4] * 6],
    2: [[0] * 7, [0] * 4 + [4] * 3],
    5: [[0] * 7, [0] * 7, [0] * 7],
}
STUDY = {1: 6, 2: 4, 5: 2}


def mean(values):
    return sum(values) / len(values)


ticks = sorted(set(FIXED) | set(SWEEP))  # steel fractions, evenly spaced on the axis
pos = {f: i for i, f in enumerate(ticks)}
fig, axes = plt.subplots(1, 2, figsize=(10, 4.4))
for (data, label, color, marker, dx) in ((FIXED, "fixed Γ = 50 from a settled bed", "tab:blue", "o", -0.08),
                                         (SWEEP, "after the up-sweep Γ = 9 → 50 at 2 Hz/s", "tab:red", "s", 0.0),
                                         (SLOW, "after the up-sweep at 1 Hz/s", "tab:purple", "^", 0.08)):
    fr = sorted(data)
    xs = [pos[f] + dx for f in fr]
    all_windows = [[w for run in data[f] for w in run] for f in fr]
    axes[0].plot(xs, [mean(w) for w in all_windows], color=color, marker=marker, ms=8, label=label + " (mean)")
    for f in fr:  # one small mark per run: its mean over its windows
        axes[0].plot([pos[f] + dx] * len(data[f]), [mean(run) for run in data[f]], ls="none", marker=marker,
                     ms=4, mfc="none", color=color, alpha=0.7)
    axes[1].plot(xs, [100 * mean([1 if v > 0 else 0 for v in w]) for w in all_windows], color=color,
                 marker=marker, ms=8, label=label)
axes[0].plot([pos[f] for f in STUDY], list(STUDY.values()), color="black", marker="*", ms=13, lw=2,
             label="study (one run per fraction)")
for ax in axes:
    ax.set_xticks(range(len(ticks)))
    ax.set_xticklabels([f"{f} %" for f in ticks])
    ax.set_xlabel("steel fraction")
    ax.grid(alpha=0.3)
axes[0].set_ylabel("convection rolls per window")
axes[0].set_ylim(-0.3, 7)
axes[0].set_title("roll count (large: mean over all windows; small: one run)", fontsize=9)
axes[1].set_ylabel("windows with rolls (%)")
axes[1].set_ylim(-5, 105)
axes[1].set_title("share of windows that convect (the rest: LS)", fontsize=9)
axes[0].legend(fontsize=8, loc="upper right")
fig.suptitle("F = 6, Γ = 50, A = 1 d: rolls against steel, fixed Γ against the study's up-sweep", fontsize=11)
fig.tight_layout()
out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "images", "fidelity_rolls_sweep.png")
fig.savefig(out, dpi=110)
print(out)
