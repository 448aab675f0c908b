#!/usr/bin/env bash
# scripts/s2_maximum.py on tables made here (ctest label `unit`): a parabola
# whose vertex lies between the sampled packings (0.66 between 0.65 and
# 0.7, where the largest sampled value is at 0.65) must come back to 1e-9;
# an unfinished or unsettled run with a larger S2, and the table's seed-mean
# row, must be left out (two seeds give their own mean); a curve that rises across the window is not located;
# every window of 4-7 packings of the parabola finds 0.66, and a lopsided top spreads them.
#
#   tests/s2_maximum.sh SOURCE_DIR
set -euo pipefail
src="$1"
work="$(mktemp -d "${TMPDIR:-/tmp}/spheroshear_s2max.XXXXXX")"
trap 'rm -rf "$work"' EXIT
cd "$work"
/usr/bin/python3 - <<'PY'
import csv
cols = ["packing_fraction", "seed", "strain", "run_strain", "S2", "S2_err", "settled"]
def table(name, rows):
    with open(name, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        w.writerows(rows)
par = lambda p: 0.9 - 20 * (p - 0.66) ** 2
rows = []
for p in (0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8):
    if p == 0.6:  # two seeds (the table's mean row is not read): their mean is the value
        rows += [[p, 1, 150, 150, par(p) + 0.05, 0.002, "True"], [p, 2, 150, 150, par(p) - 0.05, 0.002, "True"],
                 [p, "mean", 150, 150, 0.2, 0.001, "True"]]
    else:
        rows.append([p, 1, 150, 150, par(p), 0.001, "True"])
rows.append([0.72, 1, 80, 150, 0.99, 0.001, "True"])   # under way: left out
rows.append([0.68, 1, 150, 150, 0.99, 0.001, "False"])  # not settled: left out
table("parabola.csv", rows)
table("rising.csv", [[p, 1, 150, 150, 0.5 + p + 0.1 * p * p, 0.001, "True"] for p in (0.5, 0.6, 0.7, 0.8)])
skew = lambda p: 0.9 - 20 * (p - 0.66) ** 2 - 40 * (p - 0.66) ** 3  # a lopsided top: windows disagree
table("skewed.csv", [[p, 1, 150, 150, skew(p), 0.001, "True"] for p in (0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8)])
PY
/usr/bin/python3 "$src/scripts/s2_maximum.py" parabola.csv max.csv
/usr/bin/python3 "$src/scripts/s2_maximum.py" rising.csv rising_max.csv --points 4
/usr/bin/python3 "$src/scripts/s2_maximum.py" skewed.csv skewed_max.csv
/usr/bin/python3 - <<'PY'
import csv, math
r = next(csv.DictReader(open("max.csv")))
assert r["largest_S2_at"] == "0.65", r
assert r["fit_packings"] == "0.55 0.6 0.65 0.7 0.75", r
assert r["fit_seeds"] == "1 2 1 1 1", r
assert r["located"] == "True", r
assert abs(float(r["phi_max"]) - 0.66) < 1e-9, r
assert abs(float(r["S2_max"]) - 0.9) < 1e-9, r
assert float(r["chi2_per_dof"]) < 1e-12, r
# every window of an exact parabola finds its vertex
assert r["windows"] == "4 5 6 7", r
assert abs(float(r["phi_max_lo"]) - 0.66) < 1e-9 and abs(float(r["phi_max_hi"]) - 0.66) < 1e-9, r
q = next(csv.DictReader(open("rising_max.csv")))
assert q["located"] == "False" and q["phi_max"] == "", q
assert q["windows"] == "" and q["phi_max_lo"] == "", q
# a lopsided top: the windows' vertices spread, and the 5-packing answer lies inside the spread
k = next(csv.DictReader(open("skewed_max.csv")))
lo, hi, v = float(k["phi_max_lo"]), float(k["phi_max_hi"]), float(k["phi_max"])
assert hi - lo > 1e-3, k
assert lo <= v <= hi, k
print("s2_maximum: ok")
PY
