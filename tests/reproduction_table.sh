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
print("PASS")
PY
