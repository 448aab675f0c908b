#!/usr/bin/env python3
"""Where S2(phi) peaks: a weighted quadratic through the packings around the largest S2.

Reads a table of scripts/reproduction_table.py (docs/reproduction/s2_vs_phi_strain150.csv),
keeps one value per packing from the settled runs that reached their run_strain: the mean of
its seeds where it has several, else its one run (whose error is then a lower bound). Around the packing of the largest S2 it takes the `--points` packings nearest to it
(by packing), fits S2 = a + b phi + c phi^2 by weighted least squares (weights 1/err^2), and
gives the vertex phi* = -b / 2c with its error from the fit's covariance (first order, times
sqrt(chi^2 per degree of freedom) where that exceeds 1), the S2 there, and chi^2 per degree
of freedom. A vertex outside the fitted packings, or
a curvature c >= 0, is reported as not located. The same fit over every window of 4 to 7
packings (as many as there are) gives the range of the located vertices, phi_max_lo to
phi_max_hi: how much the answer depends on the window, which the fit's own error does not
say. Writes one CSV row and prints it.

  scripts/s2_maximum.py TABLE.csv OUT.csv [--points K]
"""
import argparse
import csv
import math
import sys

import numpy as np


def per_packing(rows):
    """{phi: (S2, err, seeds)} over the settled runs that reached their run_strain: one
    run's value and error, or the mean of several seeds with the larger of their combined
    errors and their spread (as reproduction_table.py's seed means, which also count runs
    under way and so are not read here)."""
    runs = {}
    for r in rows:
        if r["seed"] == "mean" or r["settled"] != "True":
            continue
        if float(r["strain"]) < float(r["run_strain"]) - 1e-9:
            continue
        runs.setdefault(float(r["packing_fraction"]), []).append((float(r["S2"]), float(r["S2_err"])))
    out = {}
    for phi, v in runs.items():
        k = len(v)
        mean = sum(x for x, _ in v) / k
        if k == 1:
            out[phi] = (mean, v[0][1], "1")
            continue
        own = math.sqrt(sum(e * e for _, e in v)) / k
        spread = math.sqrt(sum((x - mean) ** 2 for x, _ in v) / (k - 1) / k)
        out[phi] = (mean, max(own, spread), str(k))
    return out


def fit_vertex(phi, s2, err):
    """Weighted quadratic fit; returns (vertex, vertex_err, s2_at_vertex, chi2_per_dof, c)."""
    phi, s2, err = (np.asarray(v, dtype=float) for v in (phi, s2, err))
    x0 = phi.mean()  # centred, for a well-conditioned fit
    x = phi - x0
    a = np.vstack([np.ones_like(x), x, x * x]).T
    w = 1.0 / err**2
    cov = np.linalg.inv(a.T @ (a * w[:, None]))
    p = cov @ (a.T @ (w * s2))
    b, c = p[1], p[2]
    v = -b / (2 * c)
    grad = np.array([0.0, -1 / (2 * c), b / (2 * c * c)])  # d vertex / d (a, b, c)
    v_err = math.sqrt(grad @ cov @ grad)
    resid = s2 - a @ p
    dof = len(phi) - 3
    chi2 = float(np.sum(w * resid**2) / dof) if dof > 0 else float("nan")
    s2_top = p[0] + b * v + c * v * v
    if chi2 > 1:  # scatter beyond the errors (single seeds' are lower bounds): scale by it
        v_err *= math.sqrt(chi2)
    return v + x0, v_err, s2_top, chi2, c


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("table")
    ap.add_argument("out")
    ap.add_argument("--points", type=int, default=5, help="packings in the fit (at least 3)")
    args = ap.parse_args()
    if args.points < 3:
        sys.exit("s2_maximum: --points needs at least 3")
    with open(args.table, newline="") as f:
        data = per_packing(list(csv.DictReader(f)))
    if len(data) < 3:
        sys.exit(f"s2_maximum: {args.table}: {len(data)} finished packings, a quadratic needs 3")
    top = max(data, key=lambda k: data[k][0])

    def window(k):
        chosen = sorted(sorted(data, key=lambda q: (abs(q - top), q))[:k])
        v, v_err, s2_top, chi2, c = fit_vertex(chosen, [data[q][0] for q in chosen], [data[q][1] for q in chosen])
        return chosen, v, v_err, s2_top, chi2, c, c < 0 and chosen[0] <= v <= chosen[-1]

    chosen, v, v_err, s2_top, chi2, c, located = window(args.points)
    others = [window(k) for k in range(4, min(7, len(data)) + 1)]
    spans = [(k, w[1]) for k, w in zip(range(4, 8), others) if w[6]]
    row = {
        "largest_S2_at": f"{top:.6g}",
        "fit_packings": " ".join(f"{k:.6g}" for k in chosen),
        "fit_seeds": " ".join(data[k][2] for k in chosen),
        "phi_max": f"{v:.6g}" if located else "",
        "phi_max_err": f"{v_err:.3g}" if located else "",
        "S2_max": f"{s2_top:.6g}" if located else "",
        "chi2_per_dof": f"{chi2:.3g}",
        "located": str(located),
        "windows": " ".join(str(k) for k, _ in spans),
        "phi_max_lo": f"{min(x for _, x in spans):.6g}" if spans else "",
        "phi_max_hi": f"{max(x for _, x in spans):.6g}" if spans else "",
    }
    with open(args.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(row))
        w.writeheader()
        w.writerow(row)
    print(", ".join(f"{k}={v}" for k, v in row.items()))


if __name__ == "__main__":
    main()
