#!/usr/bin/python3
"""Figures of docs/reproduction.md from its tables and run directories.

    scripts/plot_reproduction.py rates RATES.csv OUT.png
    scripts/plot_reproduction.py phi S2_VS_PHI.csv [MORE.csv ...] OUT.png
    scripts/plot_reproduction.py series OUT.png RUN_DIR[::LABEL] [...]

rates: S2, theta2, -<theta_dot>/gdot and p/gdot against the shear rate, one
line per (alpha, packing), seed means where there are several seeds, with
the seed paper's numbers at gdot = 1e-6 as open black diamonds: each is one
configuration (a snapshot of its Fig. configs), not an ensemble mean, so it
carries no error bar. The seed's alpha = 4 theta2 range of 5-10 degrees
(Sec. IV, an ensemble statement) is a grey band.
phi: the same against the packing fraction, one line per (alpha, dispersity,
rate) over the rows of every table given, with the seed's phi_S2max and
phi_J as labelled dotted vertical lines and the same theta2 band.
Units: lengths 2R_s, times t0, pressure k_e/(2R_s)^2 (docs/model.md).
series: S2, theta2, p/gdot and Z against strain for a few runs, the discarded
strain of the steady-state test (spheroshear summarize --discard-strain auto,
docs/analysis.md) shaded.
"""
import csv
import json
import math
import os
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

# The seed's single configurations (Sec. III, Fig. configs): (alpha, packing) -> values at 1e-6.
SEED = {(0.01, 0.845): {"S2": 0.23, "theta2_deg": 45.0}, (4.0, 0.905): {"S2": 0.78}}
SEED_PHI = {0.01: (0.83, 0.845), 4.0: (0.67, 0.906)}  # alpha -> (phi_S2max, phi_J)
SEED_THETA2_BAND = (5.0, 10.0)  # alpha = 4, mono and bidisperse (Sec. IV)
PANELS = [("S2", "S2_err", "$S_2$ (dimensionless)", 1),
          ("theta2_deg", "theta2_err_deg", r"$\theta_2$ (deg)", 1),
          ("omega_over_rate", "omega_over_rate_err", r"$-\langle\dot\theta\rangle/\dot\gamma$ (dimensionless)", -1),
          ("pressure_over_rate", "pressure_over_rate_err", r"$p/\dot\gamma$ ($k_e t_0/(2R_s)^2$)", 1)]


def theta2_band(ax):
    ax.axhspan(*SEED_THETA2_BAND, color="0.85", zorder=0, label=r"seed, $\alpha$=4: $\theta_2$ 5-10$^\circ$ (Sec. IV)")


def read(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def points(rows):
    """Seed means where a point has several seeds, else its single run."""
    def point(r):
        return (r["alpha"], r["dispersity"], r["packing_fraction"], r["n"], r["shear_rate"], r["dt"],
                r.get("run_strain", ""))
    means = {point(r) for r in rows if r["seed"] == "mean"}
    return [r for r in rows if r["seed"] == "mean" or point(r) not in means]


def draw(rows, x_of, group_of, label_of, xlabel, out, logx, marks):
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4.2 * len(PANELS), 3.6))
    groups = {}
    for r in points(rows):
        groups.setdefault(group_of(r), []).append(r)
    for g, rs in sorted(groups.items()):
        rs.sort(key=x_of)
        for ax, (col, ecol, _, sign) in zip(axes, PANELS):
            xs = [x_of(r) for r in rs]
            ys = [sign * float(r[col]) for r in rs]
            es = [float(r[ecol]) for r in rs]
            open_ = [r["settled"] != "True" for r in rs]
            line = ax.errorbar(xs, ys, yerr=es, marker="o", ms=4, capsize=2, label=label_of(rs[0]))
            # Runs whose transient has not ended by the steady-state test: open symbols.
            ax.plot([x for x, o in zip(xs, open_) if o], [y for y, o in zip(ys, open_) if o], "o", ms=7,
                    mfc="white", mec=line[0].get_color(), zorder=5)
    marks(axes)
    theta2_band(axes[1])
    axes[0].plot([], [], "o", ms=7, mfc="white", mec="k", label="open: not settled (steady-state test)")
    for ax, (_, _, ylabel, _) in zip(axes, PANELS):
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        if logx:
            ax.set_xscale("log")
        if ylabel == PANELS[3][2]:
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.margins(y=0.12)
    axes[0].legend(fontsize=6)
    axes[1].legend(handles=[h for h in axes[1].get_legend_handles_labels()[0]
                            if not h.get_label().startswith("alpha=")], fontsize=6)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"plot_reproduction: {out}")


def rates(table, out):
    rows = read(table)

    def marks(axes):
        labelled = set()
        alphas = {float(r["alpha"]) for r in rows}
        for (alpha, phi), vals in SEED.items():
            if alpha not in alphas:  # a table of one alpha gets that alpha's snapshots only
                continue
            for ax, (col, _, _, _) in zip(axes, PANELS):
                if col in vals:
                    # One configuration each: a snapshot, not an ensemble point.
                    label = None if ax in labelled else "seed: one configuration (snapshot)"
                    labelled.add(ax)
                    ax.plot([1e-6], [vals[col]], "D", ms=8, mfc="none", mec="k", mew=1.5, label=label, zorder=6)
                    ax.annotate(f"seed snapshot, alpha={alpha:g}", (1e-6, vals[col]), fontsize=7,
                                xytext=(6, 4), textcoords="offset points")

    draw(rows, lambda r: float(r["shear_rate"]),
         lambda r: (float(r["alpha"]), r["dispersity"], float(r["packing_fraction"]), int(r["n"])),
         lambda r: f"alpha={float(r['alpha']):g} {r['dispersity']} phi={float(r['packing_fraction']):g} N={r['n']}",
         r"shear rate $\dot\gamma$ ($1/t_0$)", out, True, marks)


def phi(tables, out):
    rows = [r for t in tables for r in read(t)]

    def marks(axes):
        alphas = {float(r["alpha"]) for r in rows}
        for a, colour in zip(sorted(alphas & set(SEED_PHI)), ("tab:brown", "0.35")):
            for x, name, top in zip(SEED_PHI[a], (r"$\phi_{S_2\max}$", r"$\phi_J$"), (True, False)):
                for ax in axes:
                    ax.axvline(x, ls=":", color=colour, lw=1.2)
                # Labelled in the first panel, phi_S2max at the top and phi_J at
                # the bottom: alpha = 0.01's two lines are 0.015 apart.
                axes[0].text(x, 0.99 if top else 0.01, f"seed {name}, alpha={a:g}: {x:g} ",
                             transform=axes[0].get_xaxis_transform(), rotation=90, va="top" if top else "bottom",
                             ha="right", fontsize=6, color=colour)

    # One line per protocol too: the strain-150 seeds beside the shorter runs.
    draw(rows, lambda r: float(r["packing_fraction"]),
         lambda r: (float(r["alpha"]), r["dispersity"], float(r["shear_rate"]), int(r["n"]), r.get("run_strain", "")),
         lambda r: f"alpha={float(r['alpha']):g} {r['dispersity']} rate={float(r['shear_rate']):g} N={r['n']}"
                   + (f" strain {float(r['run_strain']):g}" if r.get("run_strain") else ""),
         r"packing fraction $\phi$ (dimensionless)", out, False, marks)


def series(out, specs):
    here = os.path.dirname(os.path.abspath(__file__))
    binary = os.environ.get("SPHEROSHEAR", os.path.join(here, "..", "build", "spheroshear"))
    cols = [("S2", "$S_2$ (dimensionless)", 1), ("theta2", r"$\theta_2$ (deg)", 180 / math.pi),
            ("pressure", r"$p/\dot\gamma$ ($k_e t_0/(2R_s)^2$)", None), ("Z", "$Z$ (contacts per particle)", 1)]
    fig, axes = plt.subplots(len(cols), 1, figsize=(7, 2.2 * len(cols)), sharex=True)
    ranges = {}
    for spec in specs:
        d, _, label = spec.partition("::")
        label = label or os.path.basename(os.path.normpath(d))
        with open(os.path.join(d, "timeseries.csv")) as f:
            rows = list(csv.DictReader(f))
        s = json.loads(subprocess.run([binary, "summarize", d, "--discard-strain", "auto"], check=True,
                                      capture_output=True, text=True).stdout)
        strain = [float(r["strain"]) for r in rows]
        rate = None
        for line in open(os.path.join(d, "scene.toml")):
            if line.startswith("shear_rate"):
                rate = float(line.split("=")[1].split("#")[0])
        for ax, (c, ylabel, k) in zip(axes, cols):
            scale = k if k is not None else 1 / rate
            ys = [float(r[c]) * scale for r in rows]
            ln, = ax.plot(strain, ys, lw=0.6, label=label)
            # The first relaxation of the random start is off any useful scale.
            late = [y for x, y in zip(strain, ys) if x > 0.5 and math.isfinite(y)]
            if c == "pressure" and late:
                lo, hi = ranges.get(c, (math.inf, -math.inf))
                ranges[c] = (min(lo, min(late)), max(hi, max(late)))
                ax.set_ylim(ranges[c][0] * 0.9, ranges[c][1] * 1.1)
            ax.axvspan(0, s["discard_strain"], color=ln.get_color(), alpha=0.08)
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
    axes[-1].set_xlabel(r"strain $\gamma$ (dimensionless)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"plot_reproduction: {out}")


def main(argv):
    if len(argv) >= 3 and argv[0] == "rates":
        rates(argv[1], argv[2])
    elif len(argv) >= 3 and argv[0] == "phi":
        phi(argv[1:-1], argv[-1])
    elif len(argv) >= 3 and argv[0] == "series":
        series(argv[1], argv[2:])
    else:
        sys.stderr.write(__doc__)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
