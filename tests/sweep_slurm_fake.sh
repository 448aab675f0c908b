#!/usr/bin/env bash
# The shipped Slurm profile (scripts/sweep/profiles/slurm) through Snakemake's
# real Slurm executor, against stand-ins for sbatch, sacct, sacctmgr, srun and
# scancel that run each job on this machine (ctest label `sweep`). It checks
# that the profile is accepted, that every run becomes one sbatch job with
# the profile's account, partition, time, memory and one CPU, that the jobs'
# steps run through srun, and that the sweep completes with its aggregate.
#
#   tests/sweep_slurm_fake.sh SPHEROSHEAR_BINARY SOURCE_DIR
#
# Exits 77 (ctest SKIP_RETURN_CODE) only when snakemake is not installed.
set -euo pipefail
bin="$1"
src="$2"
if ! command -v snakemake >/dev/null 2>&1; then
  echo "SKIP: snakemake is not installed (scripts/setup-deps installs Debian's snakemake package)"
  exit 77
fi
work="$(mktemp -d "${TMPDIR:-/tmp}/spheroshear_slurm_test.XXXXXX")"
trap '[ -n "${KEEP_TEST_DIR:-}" ] || rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
export XDG_CACHE_HOME="$work/cache"  # Snakemake's source cache, whatever $HOME is
cd "$work"
mkdir -p fake state
export FAKE_SLURM_STATE="$work/state"
export USER="${USER:-$(id -un)}"  # Snakemake's Slurm executor reads it

cat > fake/sbatch <<'EOF'
#!/usr/bin/env bash
# sbatch stand-in: runs the --wrap command in the background in -D's directory.
set -euo pipefail
st="$FAKE_SLURM_STATE"
echo "sbatch $*" >> "$st/calls"
dir=.; log=/dev/null; wrap=""
while [ $# -gt 0 ]; do
  case "$1" in
    -D) dir="$2"; shift 2 ;;
    -o) log="$2"; shift 2 ;;
    --wrap=*) wrap="${1#--wrap=}"; shift ;;
    *) shift ;;
  esac
done
id=$(( $(cat "$st/next" 2>/dev/null || echo 1000) + 1 )); echo "$id" > "$st/next"
log="${log//%j/$id}"
( cd "$dir" && SLURM_JOB_ID="$id" setsid bash -c "$wrap" > "$log" 2>&1; echo $? > "$st/$id.rc" ) < /dev/null > /dev/null 2>&1 &
echo "Submitted batch job $id"
EOF
cat > fake/sacct <<'EOF'
#!/usr/bin/env bash
# sacct stand-in: "-P -n --format=JobIdRaw,State -j ID" -> ID|STATE
st="$FAKE_SLURM_STATE"; id=""
while [ $# -gt 0 ]; do [ "$1" = "-j" ] && id="$2"; shift; done
[ -n "$id" ] || { echo "testacct"; exit 0; }
if [ ! -f "$st/$id.rc" ]; then echo "$id|RUNNING"
elif [ "$(cat "$st/$id.rc")" = 0 ]; then echo "$id|COMPLETED"
else echo "$id|FAILED"; fi
EOF
printf '#!/bin/sh\necho testacct\n' > fake/sacctmgr
printf '#!/bin/sh\necho "srun $*" >> "$FAKE_SLURM_STATE/calls"\nwhile [ $# -gt 0 ]; do case "$1" in -*) shift ;; *) break ;; esac; done\nexec "$@"\n' > fake/srun
printf '#!/bin/sh\necho "scancel $*" >> "$FAKE_SLURM_STATE/calls"\n' > fake/scancel
chmod +x fake/*
export PATH="$work/fake:$PATH"

# The shipped profile, with an account and a partition filled in.
mkdir -p profile
sed -e "s/slurm_account='CHANGE_ME'/slurm_account='testacct'/" \
    -e "s/slurm_partition='CHANGE_ME'/slurm_partition='testpart'/" \
    -e "s/^max-status-checks-per-second: .*/max-status-checks-per-second: 5/" \
    "$src/scripts/sweep/profiles/slurm/config.yaml" > profile/config.yaml
grep -q "slurm_account='testacct'" profile/config.yaml || fail "profile has no slurm_account to fill in"

cat > sweep.toml <<'EOF'
[base.system]
n = 32
packing_fraction = 0.6

[base.run]
strain = 0.5
discard_strain = 0.1

[sweep]
"physics.shear_rate" = [0.01, 0.02]
EOF

"$bin" sweep sweep.toml --out out --profile profile > sweep.log 2>&1 || { cat sweep.log; cat out/.snakemake/slurm_logs/*/* 2>/dev/null; fail "sweep through the Slurm profile failed"; }
for r in "shear_rate=0.01" "shear_rate=0.02"; do
  [ -f "out/runs/$r/summary.json" ] || fail "$r has no summary.json"
done
[ "$(grep -c '^sbatch ' state/calls)" -eq 2 ] || { cat state/calls; fail "expected one sbatch job per run"; }
for opt in "-A testacct" "-p testpart" "-t 120" "--mem 1000" "--cpus-per-task=1" "-D $work/out"; do
  [ "$(grep '^sbatch ' state/calls | grep -c -- "$opt")" -eq 2 ] || { cat state/calls; fail "sbatch without $opt"; }
done
[ "$(grep -c '^srun ' state/calls)" -eq 2 ] || { cat state/calls; fail "job steps did not run through srun"; }
[ "$(/usr/bin/python3 -c 'import csv,sys; print(len(list(csv.DictReader(open(sys.argv[1])))))' out/sweep.csv)" = 2 ] ||
  fail "sweep.csv is not one row per run"
echo "PASS"
