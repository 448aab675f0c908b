#!/usr/bin/python3
"""Error versus cost of an accuracy study (scripts/accuracy.py, docs/accuracy.md).

    plot_accuracy.py DIR/accuracy.csv [MORE.csv ...] --out accuracy.png

One column of panels per scene: top, the short-time trajectory error (RMS
over particles) against integrator force evaluations per unit strain;
bottom, the largest steady-state bias over the observables in units of its
statistical error (|z|), against the same cost. Marker shape = method; the
Pareto front of the trajectory error (no setting cheaper and more accurate)
is drawn as a line. The skin runs (cost-only knob) are left out of the front.
"""
import argparse
import csv
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

MARK = {"euler": "s", "heun": "o", "adaptive": "^"}
COLOR = {"euler": "tab:red", "heun": "tab:blue", "adaptive": "tab:green"}


def num(v):
    try:
        x = float(v)
        return x if math.isfinite(x) else None
    except (TypeError, ValueError):
        return None


def pareto(points):
    """Points (cost, err) not dominated by a cheaper and more accurate one."""
    front, best = [], math.inf
    for c, e in sorted(points):
        if e < best:
            front.append((c, e))
            best = e
    return front


def markdown(rows):
    """One table per scene: setting, trajectory error, cost, bias per observable."""
    def f(r, k, fmt):
        v = num(r.get(k))
        return fmt % v if v is not None else "-"
    for sc in dict.fromkeys(r["scene"] for r in rows):
        print("\n#### %s\n" % sc)
        print("| setting | traj. error RMS | max | force evals / strain | wall s / strain | rejected | mean dt "
              "| P bias % (z) | S2 z | theta2 z | omega z | Z z |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            if r["scene"] != sc:
                continue
            pb = num(r.get("pressure_bias"))
            pm = num(r.get("pressure"))
            pz = num(r.get("pressure_z"))
            ptxt = "%+.1f (%+.1f)" % (100 * pb / (pm - pb), pz) if None not in (pb, pm, pz) else "-"
            print("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
                r["label"].replace(" (steady reference)", " (reference)"), f(r, "traj_err_rms", "%.1e"),
                f(r, "traj_err_max", "%.1e"), f(r, "fevals_per_strain", "%.0f"), f(r, "wall_per_strain", "%.1f"),
                r.get("rejected") or "-", f(r, "mean_dt", "%.3g"), ptxt, f(r, "S2_z", "%+.1f"),
                f(r, "theta2_z", "%+.1f"), f(r, "omega_over_rate_z", "%+.1f"), f(r, "Z_z", "%+.1f")))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("csv", nargs="+")
    p.add_argument("--out", default="accuracy.png")
    p.add_argument("--markdown", action="store_true", help="print the tables of docs/accuracy.md instead")
    a = p.parse_args()
    rows = []
    for f in a.csv:
        rows += list(csv.DictReader(open(f)))
    if a.markdown:
        markdown(rows)
        return
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    fig, axes = plt.subplots(2, len(scenes), figsize=(3.6 * len(scenes), 6.4), squeeze=False)
    for k, sc in enumerate(scenes):
        top, bot = axes[0][k], axes[1][k]
        pts = []
        for r in rows:
            if r["scene"] != sc or "reference" in r["label"]:
                continue
            m = r["method"]
            cost = num(r.get("fevals_per_strain")) or num(r.get("traj_fevals_per_strain"))
            err = num(r.get("traj_err_rms"))
            z = num(r.get("bias_zmax"))
            skin_run = "_skin" in r["label"]
            if cost is None:
                continue
            face = "none" if skin_run else COLOR[m]
            if err is not None and err > 0:
                top.loglog(cost, err, MARK[m], color=COLOR[m], mfc=face)
                if not skin_run:
                    pts.append((cost, err))
                tag = r["tolerance"] if m == "adaptive" else r["dt"]
                top.annotate(tag, (cost, err), fontsize=6, xytext=(2, 2), textcoords="offset points")
            if z is not None:
                bot.semilogx(cost, z, MARK[m], color=COLOR[m], mfc=face)
        if pts:
            f = pareto(pts)
            top.loglog([c for c, _ in f], [e for _, e in f], "-", color="0.6", lw=1, zorder=0)
        top.set_title(sc, fontsize=9)
        bot.axhline(2, color="0.6", ls="--", lw=1)
        bot.set_xlabel("force evaluations per unit strain")
        if k == 0:
            top.set_ylabel("trajectory error (RMS, 2R_s)")
            bot.set_ylabel("max |bias| / stat. error")
    for m in MARK:
        axes[0][0].plot([], [], MARK[m], color=COLOR[m], label=m)
    axes[0][0].plot([], [], "o", color="tab:blue", mfc="none", label="heun, other skin")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print("wrote", a.out)


if __name__ == "__main__":
    main()
