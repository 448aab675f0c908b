#!/usr/bin/env bash
# scripts/reproduction_table.py on short real runs (ctest label `unit`):
# two seeds of one point and one run at another rate give three rows and one
# seed mean; every value is checked against `spheroshear summarize` of its
# run (scaled: theta2 in degrees, pressure over the shear rate), and the seed
# mean against the two rows.
#
#   tests/reproduction_table.sh SPHEROSHEAR_BINARY SOURCE_DIR
set -euo pipefail
bin="$1"; src="$2"
work="$(mktemp -d "${TMPDIR:-/tmp}/spheroshear_repro_table.XXXXXX")"
trap 'rm -rf "$work"' EXIT
cd "$work"
sets=(--set system.n=64 --set system.packing_fraction=0.8 --set run.strain=1.5 --set run.discard_strain=0.2
      --set output.trajectory_every_strain=0 --set output.timeseries_every_strain=0.005 --threads 1 --quiet)
"$bin" run --out runs/a --set physics.shear_rate=0.01 --set system.seed=1 "${sets[@]}"
"$bin" run --out runs/b --set physics.shear_rate=0.01 --set system.seed=2 "${sets[@]}"
"$bin" run --out runs/c --set physics.shear_rate=0.02 --set system.seed=1 "${sets[@]}"
for r in a b c; do "$bin" summarize "runs/$r" --discard-strain auto --out "$r.json"; done
/usr/bin/python3 "$src/scripts/reproduction_table.py" table.csv runs/a runs/b runs/c --binary "$bin"
/usr/bin/python3 - <<'PY'
import csv, json, math
rows = list(csv.DictReader(open("table.csv")))
assert [r["seed"] for r in rows] == ["1", "2", "mean", "1"], [r["seed"] for r in rows]
assert [r["shear_rate"] for r in rows] == ["0.01"] * 3 + ["0.02"], rows
for r, name in zip([rows[0], rows[1], rows[3]], "abc"):
    s = json.load(open(name + ".json"))
    o = s["observables"]
    rate = float(r["shear_rate"])
    def close(a, b):
        return math.isclose(float(a), b, rel_tol=1e-6, abs_tol=1e-12)
    assert close(r["S2"], o["S2"]["mean"]), (r["S2"], o["S2"])
    assert close(r["theta2_deg"], math.degrees(o["theta2"]["mean"])), r
    assert close(r["pressure_over_rate"], o["pressure"]["mean"] / rate), r
    assert close(r["Z"], o["Z"]["mean"]), r
    assert close(r["discard_strain"], s["discard_strain"]), r
    assert r["settled"] == str(s["steady_state"]["settled"]), r
    # The error is the block error, or half the halves' difference when larger
    # and the block curve has no plateau.
    for col, name_, k in (("S2", "S2", 1), ("Z", "Z", 1), ("pressure_over_rate", "pressure", 1 / rate)):
        e = o[name_]["error"] * k
        if not o[name_]["plateau"]:
            e = max(e, abs(o[name_]["halves"][0] - o[name_]["halves"][1]) / 2 * k)
        assert close(r[col + "_err"], e), (col, r[col + "_err"], e)
    assert abs(float(r["strain"]) - 1.5) < 1e-9, r
m, a, b = rows[2], rows[0], rows[1]
for col in ("S2", "Z", "pressure_over_rate", "theta2_deg"):
    mean = (float(a[col]) + float(b[col])) / 2
    assert math.isclose(float(m[col]), mean, rel_tol=1e-5), (col, m[col], mean)
    ecol = "theta2_err_deg" if col == "theta2_deg" else col + "_err"
    own = math.hypot(float(a[ecol]), float(b[ecol])) / 2
    spread = abs(float(a[col]) - float(b[col])) / 2
    assert math.isclose(float(m[ecol]), max(own, spread), rel_tol=1e-5), (col, m[ecol], own, spread)
print("table: PASS")
PY
# A protocol's fixed discard: --min-discard-strain F takes max(test's, F), the
# test's verdict kept. F sits above run a's own discard, so a broken floor
# shows in its row.
floor="$(/usr/bin/python3 -c 'import json; print(round(json.load(open("a.json"))["discard_strain"] + 0.3, 4))')"
/usr/bin/python3 "$src/scripts/reproduction_table.py" floor.csv runs/a runs/c --binary "$bin" --min-discard-strain "$floor"
for r in a c; do
  d="$(/usr/bin/python3 -c "import json; print(repr(max(json.load(open('$r.json'))['discard_strain'], $floor)))")"
  "$bin" summarize "runs/$r" --discard-strain "$d" --out "$r.floor.json"
done
FLOOR="$floor" /usr/bin/python3 - <<'PY'
import csv, json, math, os
floor = float(os.environ["FLOOR"])
rows = list(csv.DictReader(open("floor.csv")))
assert len(rows) == 2, rows
for r, name in zip(rows, "ac"):
    auto, at = json.load(open(name + ".json")), json.load(open(name + ".floor.json"))
    assert math.isclose(float(r["discard_strain"]), max(auto["discard_strain"], floor), rel_tol=1e-6), (r, floor)
    assert math.isclose(float(r["S2"]), at["observables"]["S2"]["mean"], rel_tol=1e-6), (r["S2"], at["observables"]["S2"])
    assert r["settled"] == str(auto["steady_state"]["settled"]), r
assert float(rows[0]["discard_strain"]) > json.load(open("a.json"))["discard_strain"] + 0.2, rows[0]
print("floor: PASS")
PY
# The figures of these tables: scripts/plot_reproduction.py runs on them
# (rates; phi over two tables at once) and writes a PNG.
/usr/bin/python3 "$src/scripts/plot_reproduction.py" rates table.csv rates.png
/usr/bin/python3 "$src/scripts/plot_reproduction.py" phi table.csv floor.csv phi.png
/usr/bin/python3 -c 'import sys; [sys.exit(f + ": not a PNG") for f in ("rates.png", "phi.png") if open(f, "rb").read(8) != b"\x89PNG\r\n\x1a\n"]'
# The drift check: the change over the steady part of a line through the
# means of windows of 0.25 strain, recomputed here with numpy.
/usr/bin/python3 "$src/scripts/reproduction_table.py" drift.csv runs/a runs/b --binary "$bin" --drift-window 0.25
/usr/bin/python3 - <<'PY'
import csv, math
import numpy as np
rows = [r for r in csv.DictReader(open("drift.csv")) if r["seed"] != "mean"]
assert len(rows) == 2, rows
for r in rows:
    d = float(r["discard_strain"])
    ts = [t for t in csv.DictReader(open(r["run"] + "/timeseries.csv")) if float(t["strain"]) > d]
    s = np.array([float(t["strain"]) for t in ts])
    k = np.floor((s - d) / 0.25).astype(int)
    whole = [w for w in np.unique(k) if d + (w + 1) * 0.25 <= s[-1] + 1e-9]
    assert int(r["drift_windows"]) == len(whole) >= 3, (r["drift_windows"], whole)
    x = np.array([d + (w + 0.5) * 0.25 for w in whole])
    for col, name, f in (("S2", "S2_drift", float), ("theta2", "theta2_drift_deg", lambda v: math.degrees(float(v)))):
        vals = np.array([f(t[col]) for t in ts])
        y = np.array([vals[k == w].mean() for w in whole])
        slope, icpt = np.polyfit(x, y, 1)
        span = x[-1] - x[0] + 0.25
        assert math.isclose(float(r[name]), slope * span, rel_tol=1e-5, abs_tol=1e-12), (name, r[name], slope * span)
        res = y - (slope * x + icpt)
        err = math.sqrt((res ** 2).sum() / (len(x) - 2) / ((x - x.mean()) ** 2).sum()) * span
        assert math.isclose(float(r[name.replace("drift", "drift_err") if col == "S2" else "theta2_drift_err_deg"]), err,
                            rel_tol=1e-5, abs_tol=1e-12), (name, err)
print("drift: PASS")
PY

# scripts/reproduction_structure.py on a synthetic analysis/: C_n cuts with
# shells at x' = 4.9, 5.9, 6.9 and y' = 1.0, 1.2, 1.4 on a decaying
# background, a C_vy minimum at x = 2.3 (and a deeper bin of 2 pairs at 0.8), P(theta) peaked at 7 degrees, and
# a flow profile 0.25 off affine at one strip.
mkdir -p syn/analysis
cp runs/a/scene.toml syn/
/usr/bin/python3 - <<'PY'
import csv, math
def gauss(r, c, w):
    return math.exp(-((r - c) / w) ** 2)
with open("syn/analysis/density_correlation_cuts.csv", "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["axis", "r_over_2Rs", "C_n", "C_n_err", "pairs"])
    for k in range(1, 120):
        r = 0.1 * k
        w.writerow(["x_prime", r, sum(0.8 * gauss(r, c, 0.12) for c in (4.9, 5.9, 6.9)) * math.exp(-r / 4), 0.01, 100])
    for k in range(1, 40):
        r = 0.05 * k
        w.writerow(["y_prime", r, sum(gauss(r, c, 0.04) for c in (1.0, 1.2, 1.4)) - 0.2, 0.01, 100])
with open("syn/analysis/velocity_correlation.csv", "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["axis", "r_over_2Rs", "C_vy", "C_vy_err", "pairs"])
    for k in range(0, 60):
        r = 0.1 * k
        # x = 0.8: deeper than the minimum but from 2 pairs, as where rods would overlap end to end.
        if k == 8:
            w.writerow(["x", r, -5.0, 3.0, 2])
            continue
        # Errors of 0.05 (0.025 of C_vy(0)): the bins at 2.2 and 2.4 lie within one combined error of 2.3.
        w.writerow(["x", r, 2.0 * (1 - 1.3 * gauss(r, 2.3, 1.0) * (r > 0.5)), 0.05, 100])
with open("syn/analysis/nematic_correlation.csv", "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["axis", "r_over_2Rs", "C_S2", "C_S2_err", "pairs"])
    for k in range(0, 250):
        r = 0.1 * k
        w.writerow(["x_prime", r, math.exp(-r / 5) * math.cos(2 * math.pi * r / 6.2), 1e-5, 100])
# C_theta': C(0) = 4, -1 at contact (x' = 3.1, inside 1 + alpha = 5), flat 0.2 beyond;
# a deeper bin of 3 pairs at 1.0 is skipped.
with open("syn/analysis/angular_velocity_correlation.csv", "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["axis", "r_over_2Rs", "C_thetaprime", "C_thetaprime_err", "pairs"])
    for k in range(0, 100):
        r = 0.1 * k
        c = 4.0 if k == 0 else (-1.0 if k == 31 else (0.2 if r > 5 else 0.0))
        w.writerow(["x_prime", r, -3.0 if k == 10 else c, 0.01, 3 if k == 10 else 100])
# Transverse density: peaks at y = 1, 2, 3, 4 of height 2 exp(-y / 1.6).
with open("syn/analysis/density_transverse.csv", "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["y_over_2Rs", "Ct_n", "Ct_n_err"])
    for k in range(0, 60):
        y = 0.1 * k
        w.writerow([y, sum(2 * math.exp(-m / 1.6) * gauss(y, m, 0.15) for m in (1, 2, 3, 4)), 0.001])
with open("syn/analysis/orientation_distribution.csv", "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["theta_rad", "theta_deg", "P_per_rad", "P_per_rad_err"])
    for d in range(-89, 91, 2):
        w.writerow([math.radians(d), d, 0.3 + gauss(d, 7, 20), 0.01])
with open("syn/analysis/flow_profile.csv", "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["window", "gamma0", "gamma1", "frames", "y_over_2Rs", "vx_over_rate", "vx_over_rate_err",
                "affine_vx_over_rate"])
    for y in range(10):
        w.writerow(["all", 0, 1, 10, y + 0.5, y + 0.5 + (0.25 if y == 3 else 0.01), 0.01, y + 0.5])
        w.writerow(["0", 0, 1, 10, y + 0.5, y + 3, 0.01, y + 0.5])  # a window: not the "all" profile
PY
/usr/bin/python3 "$src/scripts/reproduction_structure.py" structure.csv syn
/usr/bin/python3 - <<'PY'
import csv
rows = {r["quantity"]: r for r in csv.DictReader(open("structure.csv"))}
assert rows["Cn_peak_x'"]["value"] == "4.90 5.90 6.90", rows["Cn_peak_x'"]
assert rows["Cn_peak_y'"]["value"] == "1.00 1.20 1.40", rows["Cn_peak_y'"]
assert rows["Cvy_x_min"]["value"] == "2.30", rows["Cvy_x_min"]
assert "(100 pairs; median 100)" in rows["Cvy_x_min"]["note"], rows["Cvy_x_min"]
assert "of it span 2.20-2.40, sampled to 5.90" in rows["Cvy_x_min"]["note"], rows["Cvy_x_min"]
# exp(-r/5) cos(2 pi r/6.2) has its first maximum where tan(k r) = -1/(5 k): r = 6.01.
assert rows["CS2_period_x'"]["value"] == "6.00", rows["CS2_period_x'"]
assert rows["Ctheta_nn_x'"]["value"] == "3.10", rows["Ctheta_nn_x'"]
assert "C/C(0) = -0.250" in rows["Ctheta_nn_x'"]["note"] and "5.00-15.00: 0.050" in rows["Ctheta_nn_x'"]["note"], rows["Ctheta_nn_x'"]
assert abs(float(rows["xi_Ct_n"]["value"]) - 1.6) < 0.02, rows["xi_Ct_n"]
assert rows["P_theta_peak_deg"]["value"] == "7.0", rows["P_theta_peak_deg"]
assert rows["flow_max_dev"]["value"] == "0.250", rows["flow_max_dev"]
print("structure: PASS")
PY
