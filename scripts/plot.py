#!/usr/bin/python3
"""Figures of the seed paper's kinds from a spheroshear run directory.

Usage: /usr/bin/python3 scripts/plot.py RUN_DIR [--dpi N] [--reference REF_DIR]   (dpi default 110)

--reference REF_DIR draws the steady-state means of another run (its
summary.json: a random start of the same scene, as the seed's Sec. V figures
do) as dotted lines on the strain-window and orientation figures.

Reads RUN_DIR/analysis/*.csv (written by `spheroshear analyze RUN_DIR`) and
RUN_DIR/timeseries.csv, and writes RUN_DIR/plots/*.png. Each figure is made
only when its table exists, so a partial analysis (--what ...) plots what it
has. Lengths are in units of the small-particle diameter 2R_s, strain rates
in 1/t0 (docs/analysis.md). Needs numpy and matplotlib (Debian's
python3-matplotlib; the pyenv python on PATH has neither).
"""
import csv
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

AXES = [("x_prime", "$x'$ (parallel to $\\mathbf{S}_2$)"), ("y_prime", "$y'$ (perpendicular to $\\mathbf{S}_2$)"),
        ("x", "$x$ (flow)"), ("y", "$y$ (gradient)")]


def read(path):
    """CSV as a dict of columns: floats where they parse, strings otherwise."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    head, body = rows[0], rows[1:]
    out = {}
    for c, name in enumerate(head):
        vals = [r[c] for r in body]
        try:
            out[name] = np.array([float(v) for v in vals])
        except ValueError:
            out[name] = np.array(vals)
    return out


DPI = 110


def analysis_table(an, name):
    """RUN_DIR/analysis/NAME.csv as columns, or None when the run did not compute it."""
    path = os.path.join(an, name + ".csv")
    return read(path) if os.path.exists(path) else None


def save(fig, plots, name):
    fig.tight_layout()
    fig.savefig(os.path.join(plots, name), dpi=DPI)
    plt.close(fig)
    print("wrote", os.path.join(plots, name))


def select(t, axis):
    m = t["axis"] == axis
    return t["r_over_2Rs"][m], m


def orientation_vs_strain(run, an, plots, ref=None):
    ts_path = os.path.join(run, "timeseries.csv")
    if not os.path.exists(ts_path):
        return
    ts = read(ts_path)
    if np.all(np.isnan(ts["S2"])):
        return
    fig, (a, b) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    a.plot(ts["strain"], ts["S2"], lw=0.6, color="0.6", label="instantaneous")
    b.plot(ts["strain"], np.degrees(ts["theta2"]), lw=0.6, color="0.6", label="instantaneous")
    sw = analysis_table(an, "strain_windows")
    if sw is not None:
        mid = 0.5 * (sw["gamma0"] + sw["gamma1"])
        a.errorbar(mid, sw["S2"], yerr=sw["S2_err"], fmt="o", ms=4, color="C0", label="window average")
        b.errorbar(mid, np.degrees(sw["theta2"]), yerr=np.degrees(sw["theta2_err"]), fmt="o", ms=4, color="C0",
                   label="window average")
    reference_lines({"S2": (a, 1), "theta2": (b, 180 / math.pi)}, ref)
    a.set_ylabel("$S_2$")
    b.set_ylabel("$\\theta_2$ (degrees)")
    b.set_xlabel("strain $\\gamma$")
    a.legend(fontsize=8)
    save(fig, plots, "orientation_vs_strain.png")


def reference_lines(axes_by_name, ref):
    """Dotted lines at the reference run's steady-state means."""
    if ref is None:
        return
    for name, (ax, scale) in axes_by_name.items():
        o = ref["observables"].get(name)
        if o and o.get("mean") is not None:
            ax.axhline(o["mean"] * scale, ls=":", color="k", lw=1, label="random start")


def strain_windows(an, plots, ref=None):
    sw = analysis_table(an, "strain_windows")
    if sw is None:
        return
    mid = 0.5 * (sw["gamma0"] + sw["gamma1"])
    panels = [("pressure", "$p$ ($k_e/(2R_s)^2$)", 1), ("S2", "$S_2$", 1), ("theta2", "$\\theta_2$ (degrees)", 180 / math.pi),
              ("Z_bs_over_Z", "$Z_\\mathrm{b-s}/Z$", 1)]
    panels = [p for p in panels if p[0] in sw and not np.all(np.isnan(sw[p[0]]))]
    fig, axs = plt.subplots(len(panels), 1, figsize=(6, 1.8 * len(panels) + 0.6), sharex=True, squeeze=False)
    for ax, (col, label, scale) in zip(axs[:, 0], panels):
        ax.errorbar(mid, sw[col] * scale, yerr=sw[col + "_err"] * scale, fmt="o-", ms=4)
        ax.set_ylabel(label)
    reference_lines({col: (ax, scale) for ax, (col, _, scale) in zip(axs[:, 0], panels)}, ref)
    if ref is not None:
        axs[0, 0].legend(fontsize=8)
    axs[-1, 0].set_xlabel("strain $\\gamma$ (window centre)")
    save(fig, plots, "strain_windows.png")


def p_theta(an, plots):
    t = analysis_table(an, "orientation_distribution")
    if t is None:
        return
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.errorbar(t["theta_deg"], t["P_per_rad"], yerr=t["P_per_rad_err"], fmt="-", lw=1.2, elinewidth=0.6)
    ax.set_xlabel("$\\theta$ (degrees)")
    ax.set_ylabel("$\\mathcal{P}(\\theta)$ (1/rad)")
    ax.set_xlim(-90, 90)
    save(fig, plots, "p_theta.png")


def flow_profile(an, plots):
    t = analysis_table(an, "flow_profile")
    if t is None:
        return
    v = "vx_over_rate" if "vx_over_rate" in t else "vx"
    fig, ax = plt.subplots(figsize=(6, 4.5))
    wins = sorted(set(t["gamma0"][t["window"] == "window"]))
    step = max(1, len(wins) // 8)  # at most ~8 window curves stay readable
    for g0 in wins[::step]:
        m = (t["window"] == "window") & (t["gamma0"] == g0)
        ax.plot(t["y_over_2Rs"][m], t[v][m], lw=1, label="$\\gamma_0=%g$" % g0)
    m = t["window"] == "all"
    if m.any():
        ax.errorbar(t["y_over_2Rs"][m], t[v][m], yerr=t[v + "_err"][m], fmt="o", color="k", ms=4, label="all")
    m = t["window"] == (t["window"][0])
    ax.plot(t["y_over_2Rs"][m], t["affine_" + v][m], "k:", lw=1.5, label="linear")
    ax.set_xlabel("$y$ ($2R_s$)")
    ax.set_ylabel("$\\langle v_x(y)\\rangle/\\dot\\gamma$ ($2R_s$)" if v == "vx_over_rate" else "$v_x$")
    ax.legend(fontsize=7, ncol=2)
    save(fig, plots, "flow_profile.png")


def cut_figure(an, plots, table, value, label, normalise, out, axes=("x_prime", "y_prime", "x", "y")):
    t = analysis_table(an, table)
    if t is None:
        return
    groups = [g for g in (("x_prime", "y_prime"), ("x", "y")) if any(a in axes for a in g)]
    fig, axs = plt.subplots(1, len(groups), figsize=(5 * len(groups), 4), squeeze=False)
    for ax, group in zip(axs[0], groups):
        for axis in (a for a in group if a in axes):
            r, m = select(t, axis)
            c, e = t[value][m], t[value + "_err"][m]
            if normalise and c[0] != 0:
                c, e = c / c[0], e / abs(c[0])
            name = dict(AXES)[axis]
            ax.plot(r, c, lw=1, label=name)
            ax.fill_between(r, c - e, c + e, alpha=0.3, lw=0)
        ax.axhline(0, color="0.5", lw=0.5)
        ax.set_xlabel("$r$ ($2R_s$)")
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    save(fig, plots, out)


def density_map(an, plots):
    t = analysis_table(an, "density_correlation_map")
    if t is None:
        return
    xs, ys = np.unique(t["x_over_2Rs"]), np.unique(t["y_over_2Rs"])
    c = t["C_n"].reshape(len(ys), len(xs))
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    lim = max(1.0, np.nanpercentile(np.abs(c), 99.5))
    im = ax.imshow(c, origin="lower", extent=[xs[0], xs[-1], ys[0], ys[-1]], cmap="RdBu_r", vmin=-1, vmax=lim)
    fig.colorbar(im, ax=ax, label="$C_n(\\mathbf{r}) = g(\\mathbf{r}) - 1$")
    ax.set_xlabel("$x$ ($2R_s$)")
    ax.set_ylabel("$y$ ($2R_s$)")
    save(fig, plots, "density_map.png")


def density_transverse(an, plots):
    t = analysis_table(an, "density_transverse")
    if t is None:
        return
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.errorbar(t["y_over_2Rs"], t["Ct_n"], yerr=t["Ct_n_err"], lw=1, elinewidth=0.5)
    ax.axhline(0, color="0.5", lw=0.5)
    ax.set_xlabel("$y$ ($2R_s$)")
    ax.set_ylabel("$\\tilde C_n(y)$ (1/$2R_s$)")
    save(fig, plots, "density_transverse.png")


def correlation_lengths(an, plots):
    pk, xi = analysis_table(an, "correlation_length_peaks"), analysis_table(an, "correlation_lengths")
    if pk is None or xi is None:
        return
    obs = [o for o in ("C_n", "C_S2") if o in set(xi["observable"])]
    fig, axs = plt.subplots(1, len(obs) + 1, figsize=(4.2 * (len(obs) + 1), 4), squeeze=False)
    for ax, o in zip(axs[0], obs):
        for k, (axis, name) in enumerate(AXES):
            m = (pk["observable"] == o) & (pk["axis"] == axis)
            if not m.any():
                continue
            # Filled: peak heights of an oscillating cut; open: samples of a direct fit.
            method = pk["method"][m][0] if "method" in pk else "peaks"
            ax.errorbar(pk["r_over_2Rs"][m], pk["C"][m], yerr=pk["C_err"][m], fmt="o", ms=4, color="C%d" % k,
                        mfc="none" if method == "direct" else "C%d" % k, label="%s (%s)" % (name, method))
            f = (xi["observable"] == o) & (xi["axis"] == axis)
            if f.any() and np.isfinite(xi["xi_over_2Rs"][f][0]):
                r = np.linspace(0, pk["r_over_2Rs"][m].max(), 50)
                ax.plot(r, xi["amplitude"][f][0] * np.exp(-r / xi["xi_over_2Rs"][f][0]), color="C%d" % k, lw=1)
        ax.set_yscale("log")
        ax.set_xlabel("$r$ of the fitted points ($2R_s$)")
        ax.set_ylabel("fitted $%s$: peaks or the cut" % ("C_n" if o == "C_n" else "C_{S_2}"))
        ax.legend(fontsize=7)
    ax = axs[0][-1]
    for k, o in enumerate(obs):
        m = xi["observable"] == o
        pos = np.arange(m.sum()) + 0.15 * (2 * k - 1)
        ax.errorbar(pos, xi["xi_over_2Rs"][m], yerr=xi["xi_err"][m], fmt="s", label="$%s$" % ("C_n" if o == "C_n" else "C_{S_2}"))
    ax.set_xticks(range(len(AXES)))
    ax.set_xticklabels(["$x$", "$y$", "$x'$", "$y'$"])  # the row order of correlation_lengths.csv
    ax.set_ylabel("correlation length $\\xi$ ($2R_s$)")
    ax.legend(fontsize=8)
    save(fig, plots, "correlation_lengths.png")


def nematic_field(an, plots):
    t = analysis_table(an, "nematic_field")
    if t is None:
        return
    last = t["frame"] == t["frame"].max()
    x, y, s, th = (t[c][last] for c in ("x_over_2Rs", "y_over_2Rs", "S2", "theta2_rad"))
    ok = np.isfinite(s)
    fig, ax = plt.subplots(figsize=(5.5, 5))
    q = ax.quiver(x[ok], y[ok], (s * np.cos(th))[ok], (s * np.sin(th))[ok], s[ok], pivot="mid", headwidth=1,
                  headlength=0, headaxislength=0, cmap="viridis", clim=(0, 1))
    fig.colorbar(q, ax=ax, label="local $S_2(\\mathbf{r})$")
    ax.set_aspect("equal")
    ax.set_xlabel("$x$ ($2R_s$)")
    ax.set_ylabel("$y$ ($2R_s$)")
    ax.set_title("strain $\\gamma = %.3g$" % t["strain"][last][0], fontsize=9)
    save(fig, plots, "nematic_field.png")


def main():
    global DPI
    args = sys.argv[1:]
    if "--dpi" in args:
        k = args.index("--dpi")
        DPI = int(args[k + 1])
        del args[k:k + 2]
    ref = None
    if "--reference" in args:
        k = args.index("--reference")
        with open(os.path.join(args[k + 1], "summary.json")) as f:
            ref = json.load(f)
        del args[k:k + 2]
    if len(args) != 1:
        sys.exit(__doc__)
    run = args[0]
    an = os.path.join(run, "analysis")
    if not os.path.isdir(an):
        sys.exit("%s: no analysis/ directory; run `spheroshear analyze %s` first" % (run, run))
    plots = os.path.join(run, "plots")
    os.makedirs(plots, exist_ok=True)
    orientation_vs_strain(run, an, plots, ref)
    strain_windows(an, plots, ref)
    p_theta(an, plots)
    flow_profile(an, plots)
    cut_figure(an, plots, "velocity_correlation", "C_vy", "$C_{v_y}(r)/C_{v_y}(0)$", True, "velocity_correlation.png",
               axes=("x",))
    cut_figure(an, plots, "density_correlation_cuts", "C_n", "$C_n(r)$", False, "density_correlation.png")
    density_map(an, plots)
    density_transverse(an, plots)
    cut_figure(an, plots, "nematic_correlation", "C_S2", "$C_{S_2}(r)/C_{S_2}(0)$", True, "nematic_correlation.png")
    cut_figure(an, plots, "angular_velocity_correlation", "C_thetaprime", "$C_{\\theta'}(r)/C_{\\theta'}(0)$", True,
               "angular_velocity_correlation.png")
    correlation_lengths(an, plots)
    nematic_field(an, plots)


if __name__ == "__main__":
    main()
