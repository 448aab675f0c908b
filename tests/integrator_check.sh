#!/usr/bin/env bash
# scripts/integrator_check.py on short real runs (ctest label `unit`): a
# start, then Heun (the reference) and Euler branches from its checkpoint in
# a sweep's layout, and a copy of the reference under another name. Checks
# every mean against `spheroshear summarize`, that the copy differs from the
# reference by exactly 0 (z and paired windows), and that the reference row
# has no comparison of its own.
#
#   tests/integrator_check.sh SPHEROSHEAR_BINARY SOURCE_DIR
set -euo pipefail
bin="$1"; src="$2"
work="$(mktemp -d "${TMPDIR:-/tmp}/spheroshear_integrator_check.XXXXXX")"
trap 'rm -rf "$work"' EXIT
cd "$work"
sets=(--set system.n=64 --set system.asphericity=4 --set system.packing_fraction=0.6 --set physics.shear_rate=0.01
      --set output.trajectory_every_strain=0 --set output.timeseries_every_strain=0.01 --fixed-threads 1 --quiet)
"$bin" run --out start "${sets[@]}" --set run.strain=0.3 --set run.discard_strain=0.1
from=(--set initial.kind='"file"' --set initial.file='"start/checkpoint.bin"' --set run.strain=0.6
      --set run.discard_strain=0)
"$bin" run --out "sweep/runs/method=heun,dt=0.02" "${sets[@]}" "${from[@]}" --set integrator.method='"heun"' --set integrator.dt=0.02
"$bin" run --out "sweep/runs/method=euler,dt=0.05" "${sets[@]}" "${from[@]}" --set integrator.method='"euler"' --set integrator.dt=0.05
cp -r "sweep/runs/method=heun,dt=0.02" "sweep/runs/method=euler,dt=0.5"
/usr/bin/python3 "$src/scripts/integrator_check.py" table.csv sweep --reference heun,0.02 --window 0.1
/usr/bin/python3 - <<'PY'
import csv, json, math, subprocess, sys
rows = {(r["method"], r["dt"]): r for r in csv.DictReader(open("table.csv"))}
assert set(rows) == {("heun", "0.02"), ("euler", "0.05"), ("euler", "0.5")}, rows.keys()
ref, euler, copy = rows[("heun", "0.02")], rows[("euler", "0.05")], rows[("euler", "0.5")]
for q in ("S2", "theta2_deg", "omega", "p_over_rate", "Z"):
    assert ref[q + "_z"] == "" and ref[q + "_pair_diff"] == "", (q, ref)
    assert float(copy[q + "_z"]) == 0 and float(copy[q + "_pair_diff"]) == 0 and float(copy[q + "_pair_err"]) == 0, (q, copy)
    assert math.isfinite(float(euler[q + "_z"])) and float(euler[q + "_pair_err"]) > 0, (q, euler)
s = json.load(open("sweep/runs/method=euler,dt=0.05/summary.json"))["observables"]
assert math.isclose(float(euler["S2"]), s["S2"]["mean"], rel_tol=1e-5), (euler["S2"], s["S2"])
assert math.isclose(float(euler["theta2_deg"]), math.degrees(s["theta2"]["mean"]), rel_tol=1e-5), euler
assert math.isclose(float(euler["p_over_rate"]), s["pressure"]["mean"] / 0.01, rel_tol=1e-5), euler
assert math.isclose(float(euler["omega"]), -s["omega_over_rate"]["mean"], rel_tol=1e-5), euler
assert float(euler["fevals_per_strain"]) == 1 / (0.01 * 0.05) and float(ref["fevals_per_strain"]) == 2 / (0.01 * 0.02), (euler, ref)
assert abs(float(euler["strain"]) - 0.6) < 1e-9, euler
print("integrator_check: PASS")
PY
