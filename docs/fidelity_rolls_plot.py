#!/usr/bin/python3
"""Roll count against steel fraction, every cell length and amplitude measured so far
(docs/fidelity.md sections 7, 12.2, 13.4, 14.3, 18.2 and 19), beside the study's 6 / 4 / 2.

Docs figure only (python3-matplotlib); the numbers are the tables' rows, typed in here:
  probe    = sign changes of the time-mean column v_z over the last 100 periods
             (bench/fidelity_probe, particles);
  patterns = rolls of `shakelab patterns`' mean flow (/patterns/rolls) over 12 periods
             of rendered frames at 2000 frames/s.
F = 6, Gamma = 50, stated coefficients (except where a run says otherwise); exact sine, 400
periods, unless the label says bi-parabola ("bp", matched in amplitude or acceleration) or
another length of run.

Run:  /usr/bin/python3 docs/fidelity_rolls_plot.py
      -> docs/images/fidelity_rolls_vs_steel.png, docs/images/fidelity_rolls_vs_amplitude.png
"""
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def finish_axis(ax, title, xlabel):
    """The styling both figures share: title, x label, roll-count y axis, grid."""
    ax.set_xlabel(xlabel)
    ax.set_title(title, fontsize=10)
    ax.set_yticks([0, 2, 4, 6, 8])
    ax.set_ylim(0, 8)
    ax.grid(alpha=0.3)


def save(fig, name):
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "images", name)
    fig.savefig(out, dpi=110)
    print(out)


NAN = float("nan")
PANELS = ("particles (probe, 100 periods)", "`patterns` mean flow (12 periods of frames)")

steel_pct = [1, 2, 5]
study = [6, 4, 2]
# (label, probe counts, patterns counts) at 1 / 2 / 5 % steel
runs = [
    ("L = 100 d, A = 3 d (sec. 7)", [4, 4, 4], [2, 4, 4]),
    ("L = 150 d, A = 3 d (sec. 12.2)", [6, 6, 4], [4, 6, 2]),
    ("L = 100 d, A = 5 d (sec. 13.4)", [4, 4, 4], [4, 4, 2]),
    ("L = 150 d, A = 5 d (sec. 14.3)", [6, 6, 6], [2, 6, 4]),
    ("bp amplitude, A = 5 d, 1 500 periods (sec. 18.2)", [4, 4, 4], [2, 2, 2]),
    ("bp acceleration, A = 5 d, 3 000 periods (sec. 19)", [4, 4, 4], [2, 2, 2]),
    ("bp acceleration, up-sweep from Γ = 9 (sec. 19)", [2, 4, 4], [2, 2, 2]),
    ("bp acceleration, front/back μ = 0.5 (sec. 19)", [4, 4, 4], [4, 4, 4]),
    ("bp acceleration, A = 1 d, 3 000 periods (sec. 19)", [6, 6, 4], [6, 6, 4]),
    # probe: the whole 4 500-7 500-period mean flow; patterns: every one of 30 windows (sec. 20.1)
    ("bp acceleration, A = 1 d, 4 500–7 500 periods, 30 windows (sec. 20.1)", [6, 4, 4], [6, 4, 4]),
    # other seeds: `patterns` only, ten windows at 3 100-4 000 periods, majority count (sec. 21.1)
    ("bp acceleration, A = 1 d, seed 2, 10 windows (sec. 21.1)", [NAN] * 3, [4, 4, 4]),
    ("bp acceleration, A = 1 d, seed 3, 10 windows (sec. 21.1)", [NAN] * 3, [4, 2, 4]),
    ("bp acceleration, A = 1 d, seed 4, 10 windows (sec. 21.1)", [NAN] * 3, [2, 4, 2]),
    ("bp acceleration, A = 1 d, seed 5, 10 windows (sec. 21.1)", [NAN] * 3, [6, 4, 4]),
]
styles = [("tab:blue", "o", "-"), ("tab:orange", "s", "--"), ("tab:green", "^", "-"), ("tab:red", "D", "--"),
          ("tab:purple", "v", ":"), ("tab:brown", "P", "-."), ("tab:pink", "X", ":"), ("tab:gray", "h", "-."),
          ("tab:olive", "*", "-"), ("tab:cyan", "d", "-"), ("navy", "<", "--"), ("darkgoldenrod", ">", ":"),
          ("teal", "p", "--"), ("maroon", "8", ":")]

fig, axes = plt.subplots(1, 2, figsize=(10, 5.4), sharey=True)
pos = [0, 1, 2]  # the three steel fractions, evenly spaced
for ax, which, title in ((axes[0], 1, PANELS[0]), (axes[1], 2, PANELS[1])):
    ax.plot(pos, study, color="black", lw=2.5, marker="*", ms=12, label="study (L = 100 d)")
    for k, (run, (c, m, ls)) in enumerate(zip(runs, styles)):
        # a small horizontal offset so that equal counts stay visible
        x = [p + 0.025 * (k - 6.5) for p in pos]
        ax.plot(x, run[which], color=c, marker=m, ls=ls, label=run[0])
    ax.set_xticks(pos)
    ax.set_xticklabels([f"{s} %" for s in steel_pct])
    finish_axis(ax, title, "steel fraction")
axes[0].set_ylabel("convection rolls")
handles, labels = axes[0].get_legend_handles_labels()
fig.legend(handles, labels, fontsize=7.5, loc="lower center", ncol=3)
fig.suptitle("F = 6, Γ = 50: roll count against steel fraction", fontsize=11)
fig.tight_layout(rect=(0, 0.2, 1, 1))
save(fig, "fidelity_rolls_vs_steel.png")

# Second figure (docs/fidelity.md section 19.2): roll count against the drive amplitude at fixed
# Gamma = 50, bi-parabola matched in acceleration, 400 periods, 1 % and 5 % steel.
amps = [1, 1.5, 2, 3, 5, 8, 12]
by_amp = {  # label: (probe counts, patterns counts) over amps
    "1 % steel": ([6, 4, 4, 4, 4, 2, 0], [6, 4, 2, 2, 2, 2, 2]),
    "5 % steel": ([6, 6, 4, 4, 4, 2, 0], [6, 4, 4, 4, 2, 2, 2]),
}
fig, axes = plt.subplots(1, 2, figsize=(9.5, 4.2), sharey=True)
for ax, which, title in ((axes[0], 0, PANELS[0]), (axes[1], 1, PANELS[1])):
    for (label, counts), (c, m) in zip(by_amp.items(), (("tab:blue", "o"), ("tab:red", "s"))):
        ax.plot(amps, counts[which], color=c, marker=m, label=label)
    ax.axhspan(2, 6, color="black", alpha=0.06, label="study's range (6 → 2)")
    ax.set_xscale("log")
    ax.set_xticks(amps)
    ax.set_xticklabels([f"{a:g}" for a in amps])
    finish_axis(ax, title, "drive amplitude A / d (Γ = 50: f = 111 → 32 Hz)")
axes[0].set_ylabel("convection rolls")
axes[0].legend(fontsize=8)
fig.suptitle("F = 6, Γ = 50, bi-parabola matched in acceleration: rolls against amplitude", fontsize=11)
fig.tight_layout()
save(fig, "fidelity_rolls_vs_amplitude.png")
