#!/usr/bin/python3
"""Aggregate a spheroshear sweep (docs/operations.md, "Sweeps").

    /usr/bin/python3 scripts/sweep/aggregate.py DIR/sweep.json [--csv OUT.csv] [--plot OUT.png]

Reads every run's runs/<run>/summary.json (paths relative to the directory of
sweep.json) and writes

* OUT.csv (default DIR/sweep.csv): one row per run, in the sweep's order:
  the run's name, its swept values (one column per swept key), then for each
  observable of summary.json its steady-state mean and standard error
  (columns <name> and <name>_error) and the number of samples;
* OUT.png (default DIR/sweep.png): one panel per observable (S2 first, the
  seed paper's first figure: S2 against packing fraction, one line per shear
  rate). The x axis is the first swept numeric key (system.seed excepted);
  each combination of the other swept keys is one line. Runs that differ only
  in system.seed are replicas: a point is the mean of their means, its error
  bar the larger of the combined errors sqrt(sum err^2)/k and, with k >= 2
  replicas, the standard error of the k means.
"""
import argparse
import csv
import json
import math
import pathlib
import sys

# Panels in this order; other observables of summary.json follow.
PREFERRED = ["S2", "theta2", "omega_over_rate", "pressure", "sigma_xy", "Z"]
LABELS = {
    "S2": r"$S_2$",
    "theta2": r"$\theta_2$",
    "omega_over_rate": r"$\langle\omega\rangle/\dot\gamma$",
    "pressure": r"pressure $p$",
    "sigma_xy": r"$\sigma_{xy}$",
    "Z": r"contacts per particle $Z$",
}
REPLICA_KEYS = {"system.seed"}


def number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def fmt(v):
    if isinstance(v, float):
        return repr(v)
    return str(v)


def load(config_path):
    cfg = json.loads(config_path.read_text())
    root = config_path.parent
    rows, observables = [], []
    for run in cfg["runs"]:
        path = root / "runs" / run["name"] / "summary.json"
        try:
            summary = json.loads(path.read_text())
        except (OSError, ValueError) as e:
            sys.exit(f"aggregate.py: cannot read {path}: {e}")
        obs = summary.get("observables", {})
        for name in obs:
            if name not in observables:
                observables.append(name)
        rows.append({"run": run["name"], "params": run["params"], "obs": obs,
                     "samples": summary.get("samples")})
    return cfg, rows, observables


def write_csv(path, keys, rows, observables):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        header = ["run"] + keys
        for name in observables:
            header += [name, name + "_error"]
        w.writerow(header + ["samples"])
        for r in rows:
            line = [r["run"]] + [fmt(r["params"].get(k, "")) for k in keys]
            for name in observables:
                e = r["obs"].get(name, {})
                for field in ("mean", "error"):
                    v = e.get(field)
                    line.append("nan" if v is None else repr(float(v)))
            w.writerow(line + [r["samples"]])


def combine(values):
    """Mean of replica means and its error (see the module docstring)."""
    pts = [(m, e) for m, e in values if m is not None and math.isfinite(m)]
    if not pts:
        return math.nan, math.nan
    k = len(pts)
    mean = sum(m for m, _ in pts) / k
    errs = [e for _, e in pts if e is not None and math.isfinite(e)]
    err = math.sqrt(sum(e * e for e in errs)) / k if errs else math.nan
    if k >= 2:
        sd = math.sqrt(sum((m - mean) ** 2 for m, _ in pts) / (k - 1))
        err = sd / math.sqrt(k) if not math.isfinite(err) else max(err, sd / math.sqrt(k))
    return mean, err


def plot(path, keys, rows, observables):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    others = [k for k in keys if k not in REPLICA_KEYS]
    numeric = [k for k in others if all(number(r["params"].get(k)) for r in rows)]
    if numeric:
        xkey = numeric[0]
    elif others:
        xkey = others[0]
    else:
        xkey = keys[0]  # only replicas were swept: show them one by one
    line_keys = [k for k in others if k != xkey]
    xnum = all(number(r["params"].get(xkey)) for r in rows)
    xcats = []
    if not xnum:
        for r in rows:
            v = fmt(r["params"].get(xkey))
            if v not in xcats:
                xcats.append(v)

    groups = {}  # line -> x -> [rows]
    for r in rows:
        line = tuple(fmt(r["params"].get(k)) for k in line_keys)
        x = r["params"].get(xkey) if xnum else xcats.index(fmt(r["params"].get(xkey)))
        groups.setdefault(line, {}).setdefault(x, []).append(r)

    names = [n for n in PREFERRED if n in observables] + [n for n in observables if n not in PREFERRED
                                                         and not n.endswith("_instantaneous")]
    names = names[:6] if names else []
    ncol = min(3, max(1, len(names)))
    nrow = max(1, math.ceil(len(names) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.3 * nrow), squeeze=False)
    xs_all = [r["params"].get(xkey) for r in rows]
    logx = xnum and all(v > 0 for v in xs_all) and max(xs_all) / min(xs_all) >= 100
    for ax, name in zip(axes.flat, names):
        for line, pts in groups.items():
            xs = sorted(pts)
            ms, es = zip(*(combine([(r["obs"].get(name, {}).get("mean"), r["obs"].get(name, {}).get("error"))
                                    for r in pts[x]]) for x in xs))
            label = ", ".join(f"{k.rsplit('.', 1)[-1]} = {v}" for k, v in zip(line_keys, line)) or None
            ax.errorbar(xs, ms, yerr=es, marker="o", ms=4, capsize=3, label=label)
        ax.set_xlabel(xkey.rsplit(".", 1)[-1].replace("_", " "))
        ax.set_ylabel(LABELS.get(name, name))
        if logx:
            ax.set_xscale("log")
        if not xnum:
            ax.set_xticks(range(len(xcats)), xcats)
        if line_keys and len(groups) > 1:
            ax.legend(fontsize="small")
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    replicas = [k for k in keys if k in REPLICA_KEYS and k != xkey]
    title = f"{len(rows)} runs"
    if replicas:
        title += "; points: means over " + ", ".join(k.rsplit(".", 1)[-1] for k in replicas)
    fig.suptitle(title, fontsize="medium")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("config", type=pathlib.Path, help="DIR/sweep.json written by spheroshear sweep")
    ap.add_argument("--csv", type=pathlib.Path, help="output table (default DIR/sweep.csv)")
    ap.add_argument("--plot", type=pathlib.Path, help="output figure (default DIR/sweep.png)")
    a = ap.parse_args()
    cfg, rows, observables = load(a.config)
    keys = cfg["keys"]
    write_csv(a.csv or a.config.parent / "sweep.csv", keys, rows, observables)
    plot(a.plot or a.config.parent / "sweep.png", keys, rows, observables)


if __name__ == "__main__":
    main()
