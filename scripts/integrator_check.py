#!/usr/bin/python3
"""The steady-state integrator check of docs/accuracy.md ("Low and middle
packing"): branches of one start sheared with several integrator settings
(examples/reproduction/integrator_a4_phi*.toml), each compared with the most
accurate branch of the same start.

  integrator_check.py OUT.csv SWEEP_DIR... [--reference heun,0.01] [--window 2]

For each run of each sweep directory (runs/method=M,dt=DT) a row: the
summary.json mean and error (as scripts/reproduction_table.py) of S2, theta2 (degrees), -<theta_dot>/gdot,
p/gdot and Z; force evaluations and wall seconds per unit strain (run.json);
and against the reference branch two tests:
  * the difference of the means over the combined errors (z), and
  * paired windows: the time series cut into windows of `--window` strain,
    the mean of the window-by-window differences from the reference and its
    standard error from their scatter (pair_diff, pair_err). Branches of one
    start stay correlated for a while, so this sees a bias the unpaired z
    would miss; once they decorrelate it is no sharper than z.
A run still going is used up to its last row; `strain` says how far it got.
"""
import argparse
import csv
import glob
import json
import math
import os
import sys
import tomllib

QUANTITIES = [  # (column, summary key, time-series column, scale)
    ("S2", "S2", "S2", 1.0),
    ("theta2_deg", "theta2", "theta2", 180.0 / math.pi),
    ("omega", "omega_over_rate", "omega_over_rate", -1.0),
    ("p_over_rate", "pressure", "pressure", None),  # scaled by 1/gdot
    ("Z", "Z", "Z", 1.0),
]


def read_series(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return rows


def window_means(rows, column, window, scale):
    sums = {}
    for r in rows:
        s = float(r["strain"])
        k = int(math.ceil(s / window - 1e-9)) - 1
        if k < 0:
            continue
        a = sums.setdefault(k, [0.0, 0])
        a[0] += float(r[column]) * scale
        a[1] += 1
    return {k: a[0] / a[1] for k, a in sums.items() if a[1] > 0}


def shear_rate(scene_toml):
    with open(scene_toml, "rb") as f:
        return float(tomllib.load(f)["physics"]["shear_rate"])


def run_rows(sweep, window):
    out = []
    for d in sorted(glob.glob(os.path.join(sweep, "runs", "*"))):
        name = os.path.basename(d)
        parts = dict(p.split("=", 1) for p in name.split(","))
        if "method" not in parts or "dt" not in parts or not os.path.exists(os.path.join(d, "timeseries.csv")):
            continue
        rows = read_series(os.path.join(d, "timeseries.csv"))
        if not rows:
            continue
        gdot = shear_rate(os.path.join(d, "scene.toml"))
        rec = {"sweep": os.path.basename(os.path.normpath(sweep)), "method": parts["method"],
               "dt": float(parts["dt"]), "strain": float(rows[-1]["strain"]),
               "done": os.path.exists(os.path.join(d, "summary.json"))}
        summary = None
        if rec["done"]:
            with open(os.path.join(d, "summary.json")) as f:
                summary = json.load(f)["observables"]
            with open(os.path.join(d, "run.json")) as f:
                rj = json.load(f)
            # run.json is of the last process (a resumed run's second part):
            # per unit of the strain that process covered.
            covered = (rj["end_step"] - rj["start_step"]) * rec["dt"] * gdot
            rec["fevals_per_strain"] = rj["force_evaluations"] / covered if "force_evaluations" in rj else ""
            rec["wall_s_per_strain"] = rj["wall_time_s"] / covered
        rec["windows"] = {}
        for col, key, ts, scale in QUANTITIES:
            sc = 1.0 / gdot if scale is None else scale
            rec["windows"][col] = window_means(rows, ts, window, sc)
            if summary is not None:
                o = summary[key]
                # As scripts/reproduction_table.py: without a plateau of the
                # block curve, half the halves' difference where it is larger.
                e = o["error"]
                if not o["plateau"]:
                    e = max(e, abs(o["halves"][0] - o["halves"][1]) / 2)
                rec[col] = o["mean"] * sc
                rec[col + "_err"] = e * abs(sc)
            else:  # under way: the mean of the windows, no error
                w = list(rec["windows"][col].values())
                rec[col] = sum(w) / len(w)
                rec[col + "_err"] = ""
        out.append(rec)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("sweeps", nargs="+")
    ap.add_argument("--reference", default="heun,0.01")
    ap.add_argument("--window", type=float, default=2.0)
    a = ap.parse_args()
    ref_method, ref_dt = a.reference.split(",")
    cols = ["sweep", "method", "dt", "strain", "done", "fevals_per_strain", "wall_s_per_strain"]
    for col, *_ in QUANTITIES:
        cols += [col, col + "_err", col + "_z", col + "_pair_diff", col + "_pair_err"]
    table = []
    for sweep in a.sweeps:
        runs = run_rows(sweep, a.window)
        ref = [r for r in runs if r["method"] == ref_method and r["dt"] == float(ref_dt)]
        if not ref:
            print("integrator_check: %s: no %s run yet" % (sweep, a.reference), file=sys.stderr)
        for r in runs:
            row = {c: r.get(c, "") for c in cols}
            for col, *_ in QUANTITIES:
                if not ref or r is ref[0]:
                    continue
                q = ref[0]
                e, eq = r[col + "_err"], q[col + "_err"]
                if e != "" and eq != "" and (e > 0 or eq > 0):
                    row[col + "_z"] = (r[col] - q[col]) / math.sqrt(e * e + eq * eq)
                common = sorted(set(r["windows"][col]) & set(q["windows"][col]))
                # The last window of a run under way may be partial: paired windows are whole ones.
                full = int(min(r["strain"], q["strain"]) / a.window + 1e-9)
                diffs = [r["windows"][col][k] - q["windows"][col][k] for k in common if k < full]
                if len(diffs) >= 2:
                    m = sum(diffs) / len(diffs)
                    v = sum((x - m) ** 2 for x in diffs) / (len(diffs) - 1)
                    row[col + "_pair_diff"] = m
                    row[col + "_pair_err"] = math.sqrt(v / len(diffs))
            table.append(row)
    with open(a.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, lineterminator="\n")
        w.writeheader()
        for row in table:
            w.writerow({k: ("%.6g" % v if isinstance(v, float) else v) for k, v in row.items()})
    print("integrator_check: %d rows -> %s" % (len(table), a.out))


if __name__ == "__main__":
    main()
