#!/usr/bin/env bash
# End to end: a 2 x 2 sweep through Snakemake on this machine (ctest label
# `sweep`; docs/operations.md, "Sweeps").
#
#   tests/sweep_snakemake.sh SPHEROSHEAR_BINARY
#
# 1. --dry-run expands the runs and runs nothing;
# 2. the sweep is interrupted (SIGINT to `spheroshear sweep`, which passes it
#    to Snakemake's process group, as Ctrl-C does) once one run has finished
#    and another is under way: no further run begins, no lock is left;
# 3. the same command again finishes it: finished runs are not touched
#    (files and mtimes unchanged), interrupted runs are resumed from their
#    checkpoints and end byte for byte like an uninterrupted run of the same
#    scene, and sweep.csv has one row per run;
# 4. a third time there is nothing to do; a changed sweep into the same
#    directory is refused with exit code 2;
# 5. a lock left by a killed sweep stops the next one with a message that
#    says how to clear it, and `-- --unlock` clears it;
# 6. a sweep with a larger run.strain extends every run, byte for byte the
#    run asked for the larger strain from the start.
# Exits 77 (ctest SKIP_RETURN_CODE) only when snakemake is not installed.
set -euo pipefail
bin="$1"
if ! command -v snakemake >/dev/null 2>&1; then
  echo "SKIP: snakemake is not installed (scripts/setup-deps installs Debian's snakemake package)"
  exit 77
fi
work="$(mktemp -d "${TMPDIR:-/tmp}/spheroshear_sweep_test.XXXXXX")"
sweep_pid=""
cleanup() {
  if [ -n "$sweep_pid" ] && kill -0 "$sweep_pid" 2>/dev/null; then kill -INT "$sweep_pid" || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
export XDG_CACHE_HOME="$work/cache"  # Snakemake's source cache, whatever $HOME is
cd "$work"

# N = 64, 800,000 steps at the slower rate (the faster one finishes in half
# the steps): runs long enough that the poll below sees one run finished
# while another is under way. With a much shorter strain the whole sweep
# could end between two polls (the interrupt came too late).
cat > sweep.toml <<'EOF'
[base.system]
n = 64
asphericity = 4.0

[base.run]
strain = 32.0
discard_strain = 0.5
checkpoint_every_strain = 2.0

[base.output]
timeseries_every_strain = 0.04

[sweep]
"system.packing_fraction" = [0.7, 0.8]
"physics.shear_rate" = [2e-3, 4e-3]
EOF
runs=("packing_fraction=0.7,shear_rate=0.002" "packing_fraction=0.7,shear_rate=0.004"
      "packing_fraction=0.8,shear_rate=0.002" "packing_fraction=0.8,shear_rate=0.004")

echo "== dry run"
"$bin" sweep sweep.toml --out dry --dry-run > dry.log 2>&1 || { cat dry.log; fail "dry run failed"; }
for r in "${runs[@]}"; do
  [ -f "dry/runs/$r/scene.toml" ] || fail "dry run did not expand $r"
  [ ! -e "dry/runs/$r/timeseries.csv" ] || fail "dry run ran $r"
done
grep -Eq "^run +4 " dry.log && grep -q "This was a dry-run" dry.log || { cat dry.log; fail "dry run does not list 4 run jobs"; }

echo "== first pass, interrupted"
"$bin" sweep sweep.toml --out out --cores 2 > pass1.log 2>&1 &
sweep_pid=$!
interrupted=""
for _ in $(seq 1 1200); do  # at most 120 s
  kill -0 "$sweep_pid" 2>/dev/null || break
  done_n=0; started=""
  for r in "${runs[@]}"; do
    d="out/runs/$r"
    if [ -f "$d/summary.json" ]; then done_n=$((done_n + 1))
    elif [ -f "$d/checkpoint.bin" ] && [ "$(wc -l < "$d/timeseries.csv" 2>/dev/null || echo 0)" -gt 20 ]; then started=1
    fi
  done
  if [ "$done_n" -ge 1 ] && [ -n "$started" ]; then
    kill -INT "$sweep_pid"
    interrupted=1
    break
  fi
  sleep 0.1
done
set +e
wait "$sweep_pid"
code=$?
set -e
sweep_pid=""
[ -n "$interrupted" ] || { cat pass1.log; fail "never saw one run finished while another ran; runs too short for this machine?"; }
[ "$code" -eq 130 ] || { cat pass1.log; fail "interrupted sweep exited $code, expected 130"; }
# The sweep runs in the background of this script, so it started with SIGINT
# ignored: Snakemake must hear the forwarded signal anyway (its own words
# for it below), stop scheduling and remove its locks.
grep -q "Terminating processes on user request" pass1.log ||
  { cat pass1.log; fail "Snakemake did not hear the interrupt (it goes on scheduling runs)"; }
[ -z "$(ls -A out/.snakemake/locks 2>/dev/null)" ] || fail "the interrupted sweep left Snakemake's locks"

finished=(); partial=()
for r in "${runs[@]}"; do
  d="out/runs/$r"
  if [ -f "$d/summary.json" ]; then finished+=("$r")
  elif [ -f "$d/checkpoint.bin" ]; then partial+=("$r")
  fi
done
echo "finished: ${finished[*]}"
echo "interrupted: ${partial[*]}"
((${#finished[@]} >= 1)) || fail "no finished run"
((${#partial[@]} >= 1)) || fail "no interrupted run"
for r in "${partial[@]}"; do
  /usr/bin/python3 - "out/runs/$r/run.json" <<'PY' || fail "$r: not stopped by the signal with a checkpoint"
import json, sys
j = json.load(open(sys.argv[1]))
assert j["status"] == "interrupted" and j["exit_code"] == 130, j["status"]
PY
done
fingerprint() {  # content and mtime of a finished run's files
  for f in summary.json timeseries.csv run.json checkpoint.bin scene.toml; do
    echo "$f $(sha256sum < "out/runs/$1/$f" | cut -d' ' -f1) $(stat -c %y "out/runs/$1/$f")"
  done
}
for r in "${finished[@]}"; do fingerprint "$r" > "before-$r.txt"; done

echo "== second pass"
"$bin" sweep sweep.toml --out out --cores 2 > pass2.log 2>&1 || { cat pass2.log; fail "second pass failed"; }
for r in "${finished[@]}"; do
  fingerprint "$r" | diff "before-$r.txt" - || fail "finished run $r was touched by the second pass"
done
for r in "${partial[@]}"; do
  /usr/bin/python3 - "out/runs/$r/run.json" <<'PY' || fail "$r: not resumed from its checkpoint"
import json, sys
j = json.load(open(sys.argv[1]))
inv = j["invocations"]
assert j["status"] == "done", j["status"]
assert inv[0]["start_step"] == 0 and inv[-1]["start_step"] > 0, [i["start_step"] for i in inv]
PY
  "$bin" run "out/runs/$r/scene.toml" --out "ref/$r" --threads 1 --quiet
  cmp "out/runs/$r/timeseries.csv" "ref/$r/timeseries.csv" || fail "$r: resumed timeseries.csv differs from an uninterrupted run"
  cmp "out/runs/$r/summary.json" "ref/$r/summary.json" || fail "$r: resumed summary.json differs from an uninterrupted run"
done
for r in "${runs[@]}"; do [ -f "out/runs/$r/summary.json" ] || fail "$r has no summary.json"; done
[ -s out/sweep.png ] || fail "no sweep.png"
/usr/bin/python3 - out/sweep.csv "${runs[@]}" <<'PY' || fail "sweep.csv is not one row per run"
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
assert [r["run"] for r in rows] == sys.argv[2:], [r["run"] for r in rows]
for r in rows:
    assert r["run"].startswith("packing_fraction=" + r["system.packing_fraction"]), r
    assert float(r["S2"]) > 0 and float(r["S2_error"]) >= 0, r
PY

echo "== third pass: nothing to do"
csv_time="$(stat -c %y out/sweep.csv)"
"$bin" sweep sweep.toml --out out --cores 2 > pass3.log 2>&1 || { cat pass3.log; fail "third pass failed"; }
grep -q "Nothing to be done" pass3.log || { cat pass3.log; fail "third pass ran something"; }
[ "$(stat -c %y out/sweep.csv)" = "$csv_time" ] || fail "third pass rewrote sweep.csv"

echo "== every run job forced: Snakemake deletes its output first, no run is touched"
# The same as a job Snakemake marked incomplete because the interrupt came as
# its run ended: the rerun must find the run finished and leave it alone.
for r in "${runs[@]}"; do fingerprint "$r" > "forced-$r.txt"; done
"$bin" sweep sweep.toml --out out --cores 2 -- --forcerun run > forced.log 2>&1 || { cat forced.log; fail "forced pass failed"; }
grep -q "finished at strain" out/logs/*.log || { cat forced.log; fail "the forced jobs did not reach spheroshear resume"; }
for r in "${runs[@]}"; do
  fingerprint "$r" | diff "forced-$r.txt" - || fail "finished run $r was touched by a forced rerun of its job"
done

echo "== a changed sweep into the same directory"
sed 's/^strain = 32.0/strain = 24.0/' sweep.toml > changed.toml
set +e
"$bin" sweep changed.toml --out out --cores 2 > changed.log 2>&1
code=$?
set -e
[ "$code" -eq 2 ] || { cat changed.log; fail "a changed sweep exited $code, expected 2"; }
grep -q "refusing to mix results" changed.log || { cat changed.log; fail "no clear message for a changed sweep"; }
echo "== a lock left by a killed sweep: explained, cleared by --unlock"
sed 's/^strain = 32.0/strain = 40.0/' sweep.toml > longer.toml
mkdir -p out/.snakemake/locks
printf 'sweep.csv\nsweep.png\n' > out/.snakemake/locks/0.output.lock  # what a killed Snakemake leaves
set +e
"$bin" sweep longer.toml --out out --cores 2 > locked.log 2>&1
code=$?
set -e
[ "$code" -ne 0 ] || { cat locked.log; fail "a locked sweep directory ran"; }
grep -q -- "-- --unlock" locked.log || { cat locked.log; fail "no hint how to clear a stale lock"; }
"$bin" sweep longer.toml --out out -- --unlock > unlock.log 2>&1 || { cat unlock.log; fail "--unlock failed"; }
[ -z "$(ls -A out/.snakemake/locks 2>/dev/null)" ] || fail "--unlock left the lock"
echo "== a larger run.strain extends every run"
"$bin" sweep longer.toml --out out --cores 2 > longer.log 2>&1 || { cat longer.log; fail "extending sweep failed"; }
# (reported by the first attempt, the locked one: the expansion runs before Snakemake)
# (grep reads the files itself: `cat | grep -q` fails under pipefail when grep
# exits early and cat gets SIGPIPE)
grep -q "4 extended to a larger run.strain" locked.log longer.log || { cat locked.log longer.log; fail "the runs were not reported extended"; }
r="${runs[0]}"
/usr/bin/python3 - "out/runs/$r/run.json" <<'PY' || fail "$r: not extended by resume --strain"
import json, sys
j = json.load(open(sys.argv[1]))
assert j["status"] == "done" and j["total_strain"] == 40.0, (j["status"], j.get("total_strain"))
assert j["invocations"][-1]["total_strain_raised_from"] == 32.0, j["invocations"][-1]
PY
"$bin" run "out/runs/$r/scene.toml" --out "ref40/$r" --threads 1 --quiet
for f in timeseries.csv summary.json; do
  cmp "out/runs/$r/$f" "ref40/$r/$f" || fail "$r: extended $f differs from a run asked for strain 40 from the start"
done
# The header comment names the file a scene came from; the rest is the scene.
diff <(grep -v '^#' "out/runs/$r/scene.toml") <(grep -v '^#' "ref40/$r/scene.toml") ||
  fail "$r: extended scene.toml differs from the strain 40 scene"

echo "PASS"
