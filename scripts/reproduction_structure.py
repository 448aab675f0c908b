#!/usr/bin/python3
"""The seed's structural numbers from runs' analysis/ tables (docs/reproduction.md).

    scripts/reproduction_structure.py OUT.csv RUN_DIR [RUN_DIR ...]

Each RUN_DIR holds analysis/ (online, or `spheroshear analyze RUN_DIR`). For
each run, one row per quantity the seed's Sec. III states for rods:
  Cn_peak_x'       local maxima of C_n(x', 0) in 3.5 < x' < 8 (seed: about 5, 6, 7,
                   small-small, small-big and big-big contacts end to end)
  Cn_peak_y'       local maxima of C_n(0, y') in 0.8 < y' < 1.8 (seed: about 1, 1.2, 1.4)
  xi_Cn_x', xi_Cn_y', xi_CS2_x', xi_CS2_y'
                   decay lengths of analysis/correlation_lengths.csv, with the fit
                   method and range (seed: C_n x' ~ 4, y' ~ 1.3; C_S2 y' 1.5 at
                   0.80 growing to 5 at 0.90 and above)
  Cvy_x_min        position of the minimum of C_vy(x)/C_vy(0) for x > 0.5, over the bins
                   holding at least a tenth of the median pair count, with the span of
                   the bins within one combined error of it (seed, alpha = 4: ~18 up to
                   phi ~ 0.88, ~2 above)
  CS2_period_x'    the first peak of C_S2(x', 0) in 3 < x' < 10, one period of a decaying
                   oscillation (seed: ~6)
  Ctheta_nn_x', Ctheta_nn_y'
                   position of the minimum of C_theta'/C_theta'(0) within one rod length
                   1 + alpha, with its value and the mean beyond (seed: nearest neighbours
                   anticorrelated, zero beyond 1 + alpha)
  xi_Ct_n          decay length of the peaks of the transverse density correlation
                   (exponential fit of at least 3 positive peak heights; seed: 1-2)
  P_theta_peak_deg the maximum of P(theta)
  flow_max_dev     the largest |<v_x>/gdot - y| of the "all" flow profile (seed: linear)
Peaks are maxima over +-0.15 (2R_s, at least one bin) that stand above the values
on both sides by more than their combined error; errors are the bin spacing.
"""
import csv
import math
import os
import sys
import tomllib

SEED = {"CS2_period_x'": "about 6", "Ctheta_nn_x'": "anticorrelated, 0 beyond 1 + alpha",
        "Ctheta_nn_y'": "anticorrelated, 0 beyond 1 + alpha", "xi_Ct_n": "1-2", "Cn_peak_x'": "about 5, 6, 7", "Cn_peak_y'": "about 1, 1.2, 1.4", "xi_Cn_x'": "about 4",
        "xi_Cn_y'": "about 1.3", "xi_CS2_y'": "1.5 at 0.80, 5 at >= 0.90", "Cvy_x_min": "~18 below 0.88, ~2 above",
        "flow_max_dev": "linear (all)"}


def table(d, name):
    path = os.path.join(d, "analysis", name + ".csv")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return list(csv.DictReader(f))


def cut(rows, axis, col):
    pts = [(float(r["r_over_2Rs"]), float(r[col]), float(r[col + "_err"])) for r in rows if r["axis"] == axis]
    return sorted(p for p in pts if math.isfinite(p[1]))


def peaks(pts, lo, hi):
    spacing = min((b[0] - a[0] for a, b in zip(pts, pts[1:])), default=0.1)
    half_width = max(0.15, 1.01 * spacing)
    out = []
    for i, (r, c, e) in enumerate(pts):
        if not lo < r < hi:
            continue
        near = [q for q in pts if 0 < abs(q[0] - r) <= half_width]
        left = [q for q in near if q[0] < r]
        right = [q for q in near if q[0] > r]
        if not left or not right or any(q[1] >= c for q in near):
            continue
        drop = min(min(c - q[1] - math.hypot(e, q[2]) for q in left), min(c - q[1] - math.hypot(e, q[2]) for q in right))
        if drop > 0:
            out.append(r)
    return out


def rows_of(d):
    with open(os.path.join(d, "scene.toml"), "rb") as f:
        scene = tomllib.load(f)
    base = {"run": os.path.relpath(d), "alpha": scene["system"]["asphericity"],
            "dispersity": scene["system"]["dispersity"], "packing_fraction": scene["system"].get("packing_fraction", ""),
            "n": scene["system"]["n"], "shear_rate": scene["physics"]["shear_rate"]}
    out = []

    def add(q, value, error="", note=""):
        out.append(dict(base, quantity=q, value=value, error=error, note=note, seed=SEED.get(q, "")))

    cn = table(d, "density_correlation_cuts")
    if cn:
        spacing = min(b[0] - a[0] for a, b in zip(cut(cn, "x_prime", "C_n"), cut(cn, "x_prime", "C_n")[1:]))
        for axis, lo, hi, q in (("x_prime", 3.5, 8.0, "Cn_peak_x'"), ("y_prime", 0.8, 1.8, "Cn_peak_y'")):
            found = peaks(cut(cn, axis, "C_n"), lo, hi)
            add(q, " ".join(f"{r:.2f}" for r in found) or "none", f"{spacing:.2g}")
    xi = table(d, "correlation_lengths")
    for r in xi or []:
        if r["observable"] in ("C_n", "C_S2") and r["axis"] in ("x_prime", "y_prime"):
            q = f"xi_{r['observable'].replace('_', '')}_{r['axis'][0]}'"
            note = f"{r.get('method', 'peaks')} fit over {float(r['r_first_over_2Rs']):.2f}-{float(r['r_last_over_2Rs']):.2f}"
            if r["xi_over_2Rs"] == "nan":
                note = r["note"]
            add(q, r["xi_over_2Rs"], r["xi_err"], note)
    vy = table(d, "velocity_correlation")
    if vy:
        allx = cut(vy, "x", "C_vy")
        # Rods aligned with x cannot sit at x ~ 1 on one line without
        # overlapping by most of their length: such bins hold a handful of
        # pairs (20 in 100 frames where the rest hold thousands) whose mean
        # is a few strongly overlapping pairs, not the correlation's
        # minimum. Bins with fewer than a tenth of the median count are skipped.
        count = {float(r["r_over_2Rs"]): float(r["pairs"]) for r in vy if r["axis"] == "x"}
        pts = [p for p in allx if p[0] > 0.5]
        if pts:
            median = sorted(count[p[0]] for p in pts)[len(pts) // 2]
            pts = [p for p in pts if count[p[0]] >= 0.1 * median]
        if pts and allx[0][1] > 0:
            r, c, e = min(pts, key=lambda p: p[1])
            c0 = allx[0][1]
            # A broad minimum is located no better than the bins it cannot be
            # told apart from; one that reaches the last sampled bin may be the box's.
            near = [q for q in pts if q[1] - c < math.hypot(q[2], e)]
            add("Cvy_x_min", f"{r:.2f}", "",
                f"C_vy/C_vy(0) = {c / c0:.3f} +- {e / c0:.3f} there ({count[r]:.0f} pairs; median {median:.0f}); "
                f"the bins within one combined error of it span {near[0][0]:.2f}-{near[-1][0]:.2f}, sampled to {allx[-1][0]:.2f}")
    alpha = float(scene["system"]["asphericity"])
    cs = table(d, "nematic_correlation")
    if cs:
        # A decaying oscillation has its first maximum one period from 0;
        # later peaks are too weak, and noise too strong, for a mean spacing.
        found = peaks(cut(cs, "x_prime", "C_S2"), 3.0, 10.0)
        if found:
            add("CS2_period_x'", f"{found[0]:.2f}", "",
                "first peak beyond 3; peaks in 3-10 at " + " ".join(f"{r:.2f}" for r in found))
    th = table(d, "angular_velocity_correlation")
    if th:
        for axis, q in (("x_prime", "Ctheta_nn_x'"), ("y_prime", "Ctheta_nn_y'")):
            pts = cut(th, axis, "C_thetaprime")
            count = {float(r["r_over_2Rs"]): float(r["pairs"]) for r in th if r["axis"] == axis}
            if not pts or pts[0][0] != 0 or pts[0][1] <= 0:
                continue
            c0 = pts[0][1]
            far = [p for p in pts if p[0] > 0.5]
            median = sorted(count[p[0]] for p in far)[len(far) // 2] if far else 0
            # Contact neighbours: centres within one rod length 1 + alpha.
            near = [p for p in far if p[0] <= 1 + alpha and count[p[0]] >= 0.1 * median]
            beyond = [p[1] / c0 for p in far if 1 + alpha < p[0] <= 3 * (1 + alpha)]
            if near:
                r, c, e = min(near, key=lambda p: p[1])
                note = f"C/C(0) = {c / c0:.3f} +- {e / c0:.3f} there"
                if beyond:
                    note += f"; mean C/C(0) over {1 + alpha:.2f}-{3 * (1 + alpha):.2f}: {sum(beyond) / len(beyond):.3f}"
                add(q, f"{r:.2f}", "", note)
    ct = table(d, "density_transverse")
    if ct:
        pts = sorted((float(r["y_over_2Rs"]), float(r["Ct_n"]), float(r["Ct_n_err"])) for r in ct)
        pts = [p for p in pts if math.isfinite(p[1])]
        pk = [p for p in pts if p[0] in peaks(pts, 0.5, math.inf) and p[1] > 0 and p[2] > 0]
        if len(pk) >= 3:
            # Weighted least squares of ln(height) against y: slope -1/xi.
            w = [(h / e) ** 2 for _, h, e in pk]
            ys = [y for y, _, _ in pk]
            ls = [math.log(h) for _, h, _ in pk]
            sw, sy, sl = sum(w), sum(a * b for a, b in zip(w, ys)), sum(a * b for a, b in zip(w, ls))
            syy, syl = sum(a * b * b for a, b in zip(w, ys)), sum(a * b * c for a, b, c in zip(w, ys, ls))
            det = sw * syy - sy * sy
            slope = (sw * syl - sy * sl) / det
            if slope < 0:
                err = math.sqrt(sw / det) / slope ** 2
                add("xi_Ct_n", f"{-1 / slope:.3f}", f"{err:.3f}",
                    f"exponential fit of {len(pk)} peak heights over {pk[0][0]:.2f}-{pk[-1][0]:.2f}")
        else:
            add("xi_Ct_n", "nan", "nan", f"no length: {len(pk)} positive peaks")
    pt = table(d, "orientation_distribution")
    if pt:
        best = max(pt, key=lambda r: float(r["P_per_rad"]))
        add("P_theta_peak_deg", f"{float(best['theta_deg']):.1f}")
    fp = table(d, "flow_profile")
    if fp:
        dev = [abs(float(r["vx_over_rate"]) - float(r["affine_vx_over_rate"])) for r in fp if r["window"] == "all"]
        if dev:
            add("flow_max_dev", f"{max(dev):.3f}", "", "in units of gdot 2R_s")
    return out


def main(argv):
    if len(argv) < 2:
        sys.stderr.write(__doc__)
        return 2
    rows = [r for d in argv[1:] for r in rows_of(d)]
    cols = ["alpha", "dispersity", "packing_fraction", "n", "shear_rate", "quantity", "value", "error", "seed", "note",
            "run"]
    with open(argv[0] + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    os.replace(argv[0] + ".tmp", argv[0])
    print(f"reproduction_structure: {len(rows)} rows -> {argv[0]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
