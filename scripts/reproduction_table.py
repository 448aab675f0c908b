#!/usr/bin/python3
"""Run directories -> one table of steady-state values (docs/reproduction.md).

    scripts/reproduction_table.py OUT.csv DIR [DIR ...] [--binary B] [--discard-strain auto|S] [--min-strain S]
                                  [--min-discard-strain S] [--drift-window W]

Each DIR is a run directory (scene.toml, timeseries.csv) or a sweep directory
(its runs/*). For every run (strain: reached; run_strain: asked for), `spheroshear summarize DIR --discard-strain auto`
gives the means and block-averaging errors after the transient found by the
steady-state test (MSER-5, docs/analysis.md "Errors"); with
--min-discard-strain S never less than S (a protocol's fixed discard, such as
the seed's 20), the test's verdict `settled` kept. Where the block-size
curve of an observable reaches no plateau, its error is only a lower bound:
the table then quotes the larger of it and half the difference of the means
of the two halves of the steady part, and says so in `error_note`. Runs that
differ only in system.seed get one more row, seed = mean: the mean of their
means with the larger of sqrt(sum sigma_i^2)/k and the standard error of the
k means. With --drift-window W, the drift check of the seed's protocol: the
steady part cut into windows of W strain, the means of S2 and theta2 over
each, and a least-squares line through the window means; S2_drift and
theta2_drift_deg are its change over the steady part (slope times length),
with the error of that change from the scatter of the window means about
the line (no trend: |drift| within about 2 errors).
"""
import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tomllib

COLUMNS = ["alpha", "dispersity", "packing_fraction", "n", "shear_rate", "integrator", "dt", "seed",
           "strain", "run_strain", "discard_strain", "S2", "S2_err", "theta2_deg", "theta2_err_deg", "omega_over_rate",
           "omega_over_rate_err", "pressure_over_rate", "pressure_over_rate_err", "Z", "Z_err",
           "settled", "plateau", "error_note", "run"]
DRIFT = ["S2_drift", "S2_drift_err", "theta2_drift_deg", "theta2_drift_err_deg", "drift_windows"]
# Table value <- summary.json observable, and the factor it is scaled by.
VALUES = {"S2": ("S2", lambda s: 1.0), "theta2_deg": ("theta2", lambda s: 180.0 / math.pi),
          "omega_over_rate": ("omega_over_rate", lambda s: 1.0),
          "pressure_over_rate": ("pressure", lambda s: 1.0 / s["physics"]["shear_rate"]),
          "Z": ("Z", lambda s: 1.0)}
# The error column of each value column.
ERR = {col: ("theta2_err_deg" if col == "theta2_deg" else col + "_err") for col in VALUES}
# A point: these equal, the seed aside. run_strain (the scene's run.strain) keeps
# a protocol's runs (say strain 25 and strain 150) apart.
KEYS = ["alpha", "dispersity", "packing_fraction", "n", "shear_rate", "integrator", "dt", "run_strain"]


def default_binary():
    here = os.path.dirname(os.path.abspath(__file__))
    return os.environ.get("SPHEROSHEAR", os.path.join(here, "..", "build", "spheroshear"))


def run_dirs(paths):
    for p in paths:
        if os.path.isfile(os.path.join(p, "timeseries.csv")):
            yield p
        elif os.path.isdir(os.path.join(p, "runs")):
            for name in sorted(os.listdir(os.path.join(p, "runs"))):
                d = os.path.join(p, "runs", name)
                if os.path.isfile(os.path.join(d, "timeseries.csv")):
                    yield d
        else:
            sys.exit(f"reproduction_table: {p}: neither a run directory (timeseries.csv) nor a sweep (runs/)")


def strain_reached(d, scene):
    """The run's total strain when it finished, else its last sample's."""
    try:
        with open(os.path.join(d, "run.json")) as f:
            if json.load(f).get("status") == "done":
                return float(scene["run"]["strain"])
    except (OSError, ValueError):
        pass
    with open(os.path.join(d, "timeseries.csv"), "rb") as f:
        f.seek(0, os.SEEK_END)
        f.seek(max(0, f.tell() - 4096))
        lines = [ln for ln in f.read().decode().splitlines() if ln]
    return float(lines[-1].split(",")[1])


def summarize(d, binary, discard):
    out = subprocess.run([binary, "summarize", d, "--discard-strain", discard], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"reproduction_table: {d}: spheroshear summarize failed ({out.returncode}): {out.stderr.strip()}")
    return json.loads(out.stdout)


def row_of(d, binary, discard, min_discard=0.0):
    with open(os.path.join(d, "scene.toml"), "rb") as f:
        scene = tomllib.load(f)
    s = summarize(d, binary, discard)
    if s["discard_strain"] < min_discard:
        # The steady-state verdict does not depend on the discard asked for:
        # the summary at the floor carries the same one.
        s = summarize(d, binary, repr(min_discard))
    sysc = scene["system"]
    row = {"alpha": sysc["asphericity"], "dispersity": sysc["dispersity"],
           "packing_fraction": sysc.get("packing_fraction", ""), "n": sysc["n"],
           "shear_rate": scene["physics"]["shear_rate"], "integrator": scene["integrator"]["method"],
           "dt": scene["integrator"]["dt"], "seed": sysc["seed"], "strain": strain_reached(d, scene),
           "run_strain": float(scene["run"]["strain"]),
           "discard_strain": s["discard_strain"], "settled": s["steady_state"]["settled"], "run": os.path.relpath(d)}
    plateau, notes = True, []
    for col, (name, scale) in VALUES.items():
        o = s["observables"].get(name)
        if o is None or o["mean"] is None:
            row[col], row[ERR[col]] = "nan", "nan"
            continue
        k = scale(scene)
        err = o["error"] if o["error"] is not None else math.nan
        if not o["plateau"]:
            plateau = False
            h = o["halves"]
            if None not in h:
                halves = abs(h[0] - h[1]) / 2
                if halves > err:
                    notes.append(f"{name}: halves")
                    err = halves
        row[col] = o["mean"] * k
        row[ERR[col]] = err * abs(k)
    row["plateau"] = plateau
    row["error_note"] = "; ".join(notes) if notes else ("block" if plateau else "block (no plateau)")
    return row


def drift(d, discard, window):
    """Change over the steady part of S2 and theta2 (degrees) from a line through
    the means of windows of `window` strain, and its error; None with < 3 windows."""
    with open(os.path.join(d, "timeseries.csv"), newline="") as f:
        rows = [r for r in csv.DictReader(f) if float(r["strain"]) > discard]
    sums = {}
    for r in rows:
        k = int((float(r["strain"]) - discard) // window)
        a = sums.setdefault(k, [0.0, 0.0, 0])
        a[0] += float(r["S2"])
        a[1] += math.degrees(float(r["theta2"]))
        a[2] += 1
    last = max(sums) if sums else -1
    whole = [k for k in sorted(sums) if k < last or (float(rows[-1]["strain"]) - discard) >= (k + 1) * window - 1e-9]
    if len(whole) < 3:
        return None
    x = [discard + (k + 0.5) * window for k in whole]
    out = {"drift_windows": len(whole)}
    for col, i in (("S2", 0), ("theta2_deg", 1)):
        y = [sums[k][i] / sums[k][2] for k in whole]
        n = len(x)
        mx, my = sum(x) / n, sum(y) / n
        sxx = sum((a - mx) ** 2 for a in x)
        slope = sum((a - mx) * (b - my) for a, b in zip(x, y)) / sxx
        res = sum((b - my - slope * (a - mx)) ** 2 for a, b in zip(x, y)) / (n - 2)
        span = x[-1] - x[0] + window
        name = "S2_drift" if col == "S2" else "theta2_drift_deg"
        err = "S2_drift_err" if col == "S2" else "theta2_drift_err_deg"
        out[name] = slope * span
        out[err] = math.sqrt(res / sxx) * span
    return out


def seed_mean(rows):
    k = len(rows)
    m = {k: v for k, v in rows[0].items() if k not in DRIFT}  # a drift is one run's
    m.update({"seed": "mean", "strain": min(r["strain"] for r in rows),
              "discard_strain": max(r["discard_strain"] for r in rows),
              "settled": all(r["settled"] for r in rows), "plateau": all(r["plateau"] for r in rows),
              "error_note": f"{k} seeds", "run": " ".join(r["run"] for r in rows)})
    for col in VALUES:
        ecol = ERR[col]
        vals = [float(r[col]) for r in rows]
        errs = [float(r[ecol]) for r in rows]
        mean = sum(vals) / k
        own = math.sqrt(sum(e * e for e in errs)) / k
        spread = math.sqrt(sum((v - mean) ** 2 for v in vals) / (k - 1) / k)
        m[col], m[ecol] = mean, max(own, spread)
    return m


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("dirs", nargs="+")
    ap.add_argument("--binary", default=default_binary())
    ap.add_argument("--discard-strain", default="auto")
    ap.add_argument("--min-strain", type=float, default=0.0,
                    help="leave out runs that have reached less strain than this (still in their transient)")
    ap.add_argument("--min-discard-strain", type=float, default=0.0,
                    help="discard at least this much strain (a protocol's fixed discard)")
    ap.add_argument("--drift-window", type=float, default=0.0,
                    help="add the drift check over windows of this much strain (0: none)")
    a = ap.parse_args()
    rows = [row_of(d, a.binary, a.discard_strain, a.min_discard_strain) for d in run_dirs(a.dirs)]
    columns = COLUMNS + (DRIFT if a.drift_window > 0 else [])
    if a.drift_window > 0:
        for r in rows:
            dr = drift(r["run"], float(r["discard_strain"]), a.drift_window)
            r.update(dr if dr else {c: "" for c in DRIFT})
    short = [r for r in rows if r["strain"] < a.min_strain]
    for r in short:
        print(f"reproduction_table: left out {r['run']}: strain {r['strain']:g} < {a.min_strain:g}", file=sys.stderr)
    rows = [r for r in rows if r["strain"] >= a.min_strain]
    rows.sort(key=lambda r: tuple(str(r[k]) for k in KEYS) + (r["seed"],))
    table, groups = [], {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in KEYS), []).append(r)
    for g in groups.values():
        table.extend(g)
        if len(g) >= 2:
            table.append(seed_mean(g))
    tmp = a.out + ".tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for r in table:
            w.writerow({c: (f"{r[c]:.7g}" if isinstance(r.get(c, ""), float) else r.get(c, "")) for c in columns})
    os.replace(tmp, a.out)
    print(f"reproduction_table: {len(rows)} runs, {len(table) - len(rows)} seed means -> {a.out}")


if __name__ == "__main__":
    main()
