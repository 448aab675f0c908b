#!/usr/bin/env bash
# scripts/reproduction-campaign across machines (ctest label `unit`): a tiny
# campaign (two runs of one sweep, with frames and online analysis) is
# stopped by SIGTERM once both runs have checkpointed, saved to a store, its
# work directory deleted (a fresh machine keeps only the repository), then
# restored and run on for about a second under --hours, saved and deleted
# again, and finally restored and run to the end. Every output of both runs
# (time series, trajectory, summary, analysis, final checkpoint) must equal,
# byte for byte, that of the same campaign run without interruption.
#
#   tests/reproduction_campaign.sh SPHEROSHEAR_BINARY SOURCE_DIR
set -euo pipefail
bin="$(realpath "$1")"; src="$(realpath "$2")"
tmp="$(mktemp -d "${TMPDIR:-/tmp}/spheroshear_repro_campaign.XXXXXX")"
campaign=""
cleanup() { [ -z "$campaign" ] || kill -TERM "$campaign" 2>/dev/null || true; rm -rf "$tmp"; }
trap cleanup EXIT
cd "$tmp"
mkdir ex
cat > ex/tiny.toml <<'TOML'
[base.system]
n = 64
packing_fraction = 0.8

[base.physics]
shear_rate = 1e-4

[base.run]
strain = 2.0
discard_strain = 0.5
checkpoint_every_strain = 0.05

[base.output]
timeseries_every_strain = 0.005
trajectory_every_strain = 0.25

[base.sample]
observables = ["orientation", "strain_windows"]
every_strain = 0.05

[sweep]
"system.seed" = [1, 2]
TOML
c="$src/scripts/reproduction-campaign"
# One run at a time (REPRO_JOBS=1): the hops below stop the campaign while
# the first run is under way and the second has not finished.
export SPHEROSHEAR="$bin" REPRO_EXAMPLES="$tmp/ex" REPRO_TS_ROWS=100 REPRO_JOBS=1
runs=("sweep-tiny/runs/seed=1" "sweep-tiny/runs/seed=2")

# The reference: one uninterrupted campaign.
REPRO_STORE="$tmp/store-ref" "$c" run ref tiny > ref.log 2>&1 || { cat ref.log; exit 1; }
for r in "${runs[@]}"; do [ -f "ref/$r/summary.json" ] || { echo "reference run $r did not finish"; cat ref.log; exit 1; }; done

export REPRO_STORE="$tmp/store"
# Hop 1: stopped by a signal once both runs have a checkpoint.
"$c" run a tiny > hop1.log 2>&1 & campaign=$!
for _ in $(seq 1 2400); do
  [ -f "a/${runs[0]}/checkpoint.bin" ] && [ -f "a/${runs[1]}/checkpoint.bin" ] && break
  kill -0 "$campaign" 2>/dev/null || break
  sleep 0.05
done
kill -TERM "$campaign" 2>/dev/null || true
rc=0; wait "$campaign" || rc=$?; campaign=""
[ "$rc" -eq 130 ] || { echo "hop 1: exit $rc, expected 130 (stopped and saved)"; cat hop1.log; exit 1; }
unfinished=0
for r in "${runs[@]}"; do
  a="store/${r%%/runs/*}/${r##*/}/state.tar.xz"
  [ -f "$a" ] || { echo "hop 1: no archive $a"; cat hop1.log; exit 1; }
  ls "$(dirname "$a")"/timeseries.0000.csv.xz > /dev/null || { echo "hop 1: no time series blocks"; exit 1; }
  list="$(xz -dc "$a" | tar -tf -)"
  grep -qx checkpoint.bin <<< "$list" || { echo "hop 1: $a holds no checkpoint.bin"; exit 1; }
  grep -qx summary.json <<< "$list" || unfinished=$((unfinished + 1))
done
# Were both runs done before the stop, nothing would be resumed below.
[ "$unfinished" -gt 0 ] || { echo "hop 1: both runs finished before the stop: the test resumes nothing"; exit 1; }
# A full block of the time series is written once: later saves leave it.
block="store/sweep-tiny/seed=1/timeseries.0000.csv.xz"
[ -f "store/sweep-tiny/seed=1/timeseries.0001.csv.xz" ] || { echo "hop 1: fewer than two blocks"; exit 1; }
inode="$(stat -c %i "$block")"
rm -rf a

# Hop 2: a fresh directory, restored, stopped by --hours (about a second).
rc=0; "$c" run a --hours 0.0003 tiny > hop2.log 2>&1 || rc=$?
[ "$rc" -eq 0 ] || { echo "hop 2: exit $rc"; cat hop2.log; exit 1; }
grep -q "restored 2 runs" hop2.log || { echo "hop 2: the two stored runs were not restored"; cat hop2.log; exit 1; }
rm -rf a

# Hop 3: restored again and run to the end.
rc=0; "$c" run a tiny > hop3.log 2>&1 || rc=$?
[ "$rc" -eq 0 ] || { echo "hop 3: exit $rc"; cat hop3.log; exit 1; }
grep -q "restored 2 runs" hop3.log || { echo "hop 3: the two stored runs were not restored"; cat hop3.log; exit 1; }

fail=0
for r in "${runs[@]}"; do
  for f in timeseries.csv trajectory.gsd summary.json checkpoint.bin analysis/summary.json; do
    [ -f "ref/$r/$f" ] || { echo "reference lacks $r/$f"; fail=1; }
  done
  # Every output but run.json (wall times, command lines) and the previous checkpoint.
  while IFS= read -r f; do
    cmp -s "ref/$r/$f" "a/$r/$f" || { echo "differs from the uninterrupted campaign: $r/$f"; fail=1; }
  done < <(cd "ref/$r" && find . -type f ! -name run.json ! -name checkpoint.prev.bin | sort)
done
# restore never overwrites a run the work directory holds.
before="$(sha256sum "a/${runs[0]}/checkpoint.bin")"
"$c" restore a > restore.log 2>&1
grep -q "restored 0 runs" restore.log || { echo "restore replaced runs the work directory holds"; cat restore.log; fail=1; }
[ "$before" = "$(sha256sum "a/${runs[0]}/checkpoint.bin")" ] || { echo "restore changed a held checkpoint"; fail=1; }
[ "$inode" = "$(stat -c %i "$block")" ] || { echo "a full time-series block was rewritten by a later save"; fail=1; }
# An unchanged run leaves its files' bytes alone.
s1="$(sha256sum store/sweep-tiny/*/*)"
"$c" save a > save.log 2>&1
grep -q "(0 changed" save.log || { echo "a second save of unchanged runs rewrote files"; cat save.log; fail=1; }
[ "$s1" = "$(sha256sum store/sweep-tiny/*/*)" ] || fail=1
[ "$fail" -eq 0 ] && echo "campaign: PASS"
exit "$fail"
