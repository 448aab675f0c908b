#!/usr/bin/env bash
# Sweeps on a real Slurm (ctest label `slurm`; docs/operations.md, "On a
# Slurm cluster"): a private one-node cluster (tests/slurm/cluster.sh) runs
# the jobs of `spheroshear sweep --profile` with the shipped profile, from a
# copy of spheroshear installed (cmake --install) into this test's
# temporary directory.
#
#   tests/slurm/sweep_slurm.sh SOURCE_DIR BUILD_DIR
#
# 1. a 2 x 2 sweep: one sbatch job per point with the profile's partition,
#    time limit, memory and one CPU (scontrol show job), the installed binary
#    in every job, outputs and sweep.csv byte for byte those of the same
#    sweep run locally;
# 2. a run longer than its job's 1-minute limit: SIGTERM from --signal, a
#    checkpoint and exit 130, Snakemake submits the job again
#    (restart-times), which resumes; one sweep invocation, and the outputs
#    byte for byte those of an uninterrupted run;
# 3. a job killed with scancel --signal=KILL after a checkpoint: the next
#    sweep invocation resumes it from the checkpoint in one new job and does
#    not touch the finished run (contents and mtimes);
# 4. a point whose scene cannot start (exit 2): the sweep names the point and
#    the message, and the other points finish.
# Needs root (slurmd runs as root, and the cluster runs in network and PID
# namespaces of its own whose only interface is the loopback). Exits 77
# (ctest SKIP_RETURN_CODE) only when the Slurm packages are missing and
# cannot be installed.
set -euo pipefail
src="$(cd "$1" && pwd)"
build="$(cd "$2" && pwd)"
. "$src/tests/slurm/cluster.sh"

if [ -z "${SPHEROSHEAR_SLURM_NETNS:-}" ]; then
  [ "$(id -u)" -eq 0 ] || { echo "FAIL: needs root (slurmd runs as root; the cluster uses namespaces)"; exit 1; }
  tools=(munged slurmctld slurmd sbatch scontrol scancel sinfo unshare ip snakemake)
  missing() { for t in "${tools[@]}"; do command -v "$t" >/dev/null 2>&1 || echo "$t"; done; }
  if [ -n "$(missing)" ]; then
    echo "== installing the Slurm packages (scripts/setup-deps): missing $(missing | tr '\n' ' ')"
    "$src/scripts/setup-deps" < /dev/null || true
    if [ -n "$(missing)" ]; then
      echo "SKIP: $(missing | tr '\n' ' ')not installed and scripts/setup-deps could not install them"
      exit 77
    fi
  fi
  unshare --net --pid --fork --mount-proc true ||
    { echo "FAIL: cannot create network, PID and mount namespaces (unshare); a container needs CAP_SYS_ADMIN"; exit 1; }
fi
cluster_enter_netns "$@"

work="$(mktemp -d "${TMPDIR:-/tmp}/spheroshear_slurm.XXXXXX")"
chmod 755 "$work"  # munged wants every directory above its socket open to all
cleanup() {
  local rc=$?
  cluster_stop || rc=1
  if [ -n "${KEEP_TEST_DIR:-}" ]; then echo "kept $work"; else rm -rf "$work"; fi
  exit "$rc"
}
trap cleanup EXIT
fail() {
  echo "FAIL: $*" >&2
  tail -n 20 "$cluster_dir/log/slurmctld.log" >&2 || true
  exit 1
}
cd "$work"
export USER="${USER:-$(id -un)}"   # Snakemake's Slurm executor reads it
export XDG_CACHE_HOME="$work/cache"

echo "== install into $work/prefix"
cmake --install "$build" --prefix "$work/prefix" > install.log || { cat install.log; fail "cmake --install"; }
bin="$work/prefix/bin/spheroshear"
share="$work/prefix/share/spheroshear/scripts"
[ -x "$bin" ] && [ -f "$share/sweep/Snakefile" ] && [ -f "$share/sweep/profiles/slurm/config.yaml" ] ||
  fail "installed tree lacks bin/spheroshear or share/spheroshear/scripts/sweep"

cluster_start "$work/cluster"

# The shipped profile (the installed copy) with this cluster's partition.
profile() {  # DIR [sed expressions...]
  local d="$1"; shift
  mkdir -p "$d"
  sed -e "s/slurm_partition='CHANGE_ME'/slurm_partition='sweeptest'/" "$@" \
    "$share/sweep/profiles/slurm/config.yaml" > "$d/config.yaml"
  grep -q "slurm_partition='sweeptest'" "$d/config.yaml" || fail "profile has no slurm_partition to fill in"
}
profile profile
# Slurm job ids of a run, in order, from its log's "== TIME run|resume DIR (Slurm job ID)" lines.
job_ids() { sed -n 's/^== .* (Slurm job \([0-9]*\))$/\1/p' "$1/logs/$2.log"; }
job_field() { scontrol show job -o "$1" | tr ' ' '\n' | sed -n "s/^$2=//p"; }
# A B [FILE...]: byte for byte. A checkpoint embeds its scene with a comment
# naming the scene's path, so only runs started from the same path compare it.
same_outputs() {
  local a="$1" b="$2"; shift 2
  for f in timeseries.csv summary.json trajectory.gsd "$@"; do
    [ -e "$a/$f" ] || [ -e "$b/$f" ] || continue
    cmp "$a/$f" "$b/$f" || return 1
  done
}
fingerprint() {  # a run directory's files: content and mtime
  for f in "$1"/*; do echo "$(basename "$f") $(sha256sum < "$f" | cut -d' ' -f1) $(stat -c %y "$f")"; done
}

echo "== case 1: a 2 x 2 sweep, one job per point"
# The scene of cases 1 and 4 (a run of a second or two).
cat > scene32.toml <<'EOF'
[system]
n = 32
packing_fraction = 0.6

[physics]
shear_rate = 0.01

[run]
strain = 2.0
discard_strain = 0.2

[output]
timeseries_every_strain = 0.05
trajectory_every_strain = 0.5
EOF
printf 'base = "scene32.toml"\n\n[sweep]\n"system.packing_fraction" = [0.6, 0.7]\n"physics.shear_rate" = [0.01, 0.02]\n' > c1.toml
runs1=("packing_fraction=0.6,shear_rate=0.01" "packing_fraction=0.6,shear_rate=0.02"
       "packing_fraction=0.7,shear_rate=0.01" "packing_fraction=0.7,shear_rate=0.02")
t0=$SECONDS
"$bin" sweep c1.toml --out slurm1 --profile profile > c1.log 2>&1 || { cat c1.log; fail "case 1: sweep on Slurm failed"; }
echo "sweep on Slurm: $((SECONDS - t0)) s"
"$bin" sweep c1.toml --out local1 --cores 2 > c1-local.log 2>&1 || { cat c1-local.log; fail "case 1: local sweep failed"; }
grep -q "\"scripts\": \"$share\"" slurm1/sweep.json || fail "case 1: the installed binary did not use its own scripts: $(grep scripts slurm1/sweep.json)"
cmp slurm1/sweep.csv local1/sweep.csv || fail "case 1: sweep.csv differs from the local sweep"
[ "$(wc -l < slurm1/sweep.csv)" -eq 5 ] || fail "case 1: sweep.csv is not one row per point"
declare -A seen=()
for r in "${runs1[@]}"; do
  same_outputs "slurm1/runs/$r" "local1/runs/$r" checkpoint.bin || fail "case 1: $r differs from the local run"
  mapfile -t ids < <(job_ids slurm1 "$r")
  [ "${#ids[@]}" -eq 1 ] || fail "case 1: $r ran in ${#ids[@]} jobs, expected 1: ${ids[*]}"
  id="${ids[0]}"
  [ -z "${seen[$id]:-}" ] || fail "case 1: job $id ran two points"
  seen[$id]=1
  line="$(scontrol show job -o "$id")"
  echo "  $r: job $id $(job_field "$id" JobState) $(job_field "$id" Partition) TimeLimit=$(job_field "$id" TimeLimit) mem=$(job_field "$id" MinMemoryNode) cpus=$(job_field "$id" NumCPUs)"
  for want in JobState=COMPLETED Partition=sweeptest TimeLimit=02:00:00 MinMemoryNode=1000M NumCPUs=1 \
              CPUs/Task=1 ExitCode=0:0 "WorkDir=$work/slurm1" "StdOut=$work/slurm1/.snakemake/slurm_logs/rule_run/$id.log"; do
    tr ' ' '\n' <<< "$line" | grep -qxF -- "$want" || fail "case 1: job $id lacks $want: $line"
  done
  /usr/bin/python3 - "slurm1/runs/$r/run.json" "$bin" <<'PY' || fail "case 1: $r did not run the installed binary"
import json, sys
inv = json.load(open(sys.argv[1]))["invocations"]
assert len(inv) == 1 and inv[0]["command_line"].startswith(sys.argv[2] + " run "), inv[0]["command_line"]
PY
done
jobs_here="$(scontrol show job -o | grep -c "WorkDir=$work/slurm1 ")" || true
[ "$jobs_here" -eq 4 ] || fail "case 1: $jobs_here Slurm jobs for the sweep, expected 4 (the aggregate runs locally)"

echo "== case 2: a run longer than its 1-minute limit, resubmitted until done"
# About 80 s of work on this machine (measured by a run of strain 100), while
# SIGTERM comes 10-40 s into a job (startup included): 50 s before its limit,
# at slurmctld's next 30-s time-limit check. The margin is for a calibration
# measured while other tests load the machine: the job may run twice as fast.
# The scene of cases 2 and 3 (their strain set below).
cat > scene64.toml <<'EOF'
[system]
n = 64
packing_fraction = 0.7

[physics]
shear_rate = 0.01

[run]
strain = 100.0
discard_strain = 0.5
checkpoint_every_strain = 20.0

[output]
timeseries_every_strain = 0.5
trajectory_every_strain = 10.0
EOF
"$bin" run scene64.toml --out calib --threads 1 --quiet
rate="$(/usr/bin/python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["invocations"][-1]["steps_per_second"])' calib/run.json)"
steps="$(/usr/bin/python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["invocations"][-1]["end_step"])' calib/run.json)"
strain2="$(/usr/bin/python3 -c "print(round(max(100.0, 100.0 * 80.0 * $rate / $steps)))")"
echo "calibration: $rate steps/s at N = 64: strain $strain2 for about 80 s"
sed "s/^strain = 100.0/strain = $strain2.0/" scene64.toml > c2base.toml
printf 'base = "c2base.toml"\n\n[sweep]\n"system.seed" = [1]\n' > c2.toml
profile profile2 -e "s/\"runtime=[0-9]*\"/\"runtime=1\"/" -e "s/--signal TERM@[0-9]*/--signal TERM@50/" \
  -e "s/^restart-times: .*/restart-times: 10/"
grep -q '"runtime=1"' profile2/config.yaml && grep -q "TERM@50" profile2/config.yaml || fail "case 2: profile not adapted"
"$bin" sweep c2.toml --out slurm2 --dry-run > /dev/null 2>&1
"$bin" run slurm2/runs/seed=1/scene.toml --out ref2 --threads 1 --quiet &
ref_pid=$!
t0=$SECONDS
"$bin" sweep c2.toml --out slurm2 --profile profile2 > c2.log 2>&1 || { cat c2.log; fail "case 2: sweep failed"; }
echo "sweep on Slurm: $((SECONDS - t0)) s"
wait "$ref_pid" || fail "case 2: reference run failed"
mapfile -t ids < <(job_ids slurm2 seed=1)
echo "  jobs: ${ids[*]}"
((${#ids[@]} >= 2)) || { cat slurm2/logs/seed=1.log; fail "case 2: the run was not interrupted by its time limit (jobs: ${ids[*]})"; }
grep -q "Trying to restart job" c2.log || fail "case 2: Snakemake did not restart the job"
last=$((${#ids[@]} - 1))
for i in "${!ids[@]}"; do
  id="${ids[i]}"
  state="$(job_field "$id" JobState)"
  echo "  job $id: $state TimeLimit=$(job_field "$id" TimeLimit) RunTime=$(job_field "$id" RunTime) ExitCode=$(job_field "$id" ExitCode)"
  [ "$(job_field "$id" TimeLimit)" = "00:01:00" ] || fail "case 2: job $id has no 1-minute limit"
  if [ "$i" -lt "$last" ]; then
    [ "$state" = FAILED ] || fail "case 2: interrupted job $id is $state, expected FAILED"
  else
    [ "$state" = COMPLETED ] || fail "case 2: last job $id is $state"
  fi
done
[ "$(grep -c '^== .* exit 130$' slurm2/logs/seed=1.log)" -eq "$last" ] && grep -q '^== .* exit 0$' slurm2/logs/seed=1.log ||
  { cat slurm2/logs/seed=1.log; fail "case 2: expected exit 130 from every job but the last"; }
/usr/bin/python3 - slurm2/runs/seed=1/run.json "$last" <<'PY' || fail "case 2: not checkpointed at each SIGTERM and resumed there"
import json, sys
inv = json.load(open(sys.argv[1]))["invocations"]
assert len(inv) == int(sys.argv[2]) + 1, len(inv)
for a, b in zip(inv, inv[1:]):
    assert a["status"] == "interrupted" and a["exit_code"] == 130, a["status"]
    assert b["start_step"] == a["end_step"] > a["start_step"], (a["end_step"], b["start_step"])
assert inv[-1]["status"] == "done" and inv[0]["start_step"] == 0
print("  invocations (start_step, end_step, status):", [(i["start_step"], i["end_step"], i["status"]) for i in inv])
PY
same_outputs slurm2/runs/seed=1 ref2 || fail "case 2: outputs differ from the uninterrupted run"

echo "== case 3: a job killed with SIGKILL after a checkpoint; the next sweep resumes it"
printf 'base = "scene64.toml"\n\n[sweep]\n"run.strain" = [2.0, STRAIN3]\n' > c3.toml
strain3="$(/usr/bin/python3 -c "print(round(max(20.0, 100.0 * 20.0 * $rate / $steps)))")"
sed -i "s/STRAIN3/$strain3.0/" c3.toml
short="strain=2"; long="strain=$strain3"
"$bin" sweep c3.toml --out slurm3 --profile profile -- --restart-times 0 > c3a.log 2>&1 &
sweep_pid=$!
killed=""
for _ in $(seq 1 600); do  # at most 120 s
  kill -0 "$sweep_pid" 2>/dev/null || break
  if [ -f "slurm3/runs/$short/summary.json" ] && [ -f "slurm3/runs/$long/checkpoint.prev.bin" ]; then
    id="$(job_ids slurm3 "$long" | tail -n 1)"
    # Step 0 (the job's srun, running the run): `scancel --signal=KILL ID`
    # of the whole job would cancel it as scancel does, SIGTERM first.
    scancel --signal=KILL "$id.0"
    killed="$id"
    break
  fi
  sleep 0.2
done
[ -n "$killed" ] || { cat c3a.log; fail "case 3: never saw a checkpoint of $long while $short was finished"; }
set +e
wait "$sweep_pid"
code=$?
set -e
[ "$code" -ne 0 ] || fail "case 3: the sweep with a killed job exited 0"
[ ! -e "slurm3/runs/$long/summary.json" ] || fail "case 3: $long finished although killed"
echo "  killed job $killed: $(job_field "$killed" JobState) ExitCode=$(job_field "$killed" ExitCode)"
[ "$(job_field "$killed" JobState)" = FAILED ] || fail "case 3: killed job is $(job_field "$killed" JobState)"
# Killed hard: neither spheroshear (run.json) nor the job's shell (the exit line) saw it.
[ ! -e "slurm3/runs/$long/run.json" ] || fail "case 3: the killed run wrote run.json: not a hard kill"
tail -n 1 "slurm3/logs/$long.log" | grep -q "^== .* run runs/$long (Slurm job $killed)$" ||
  { cat "slurm3/logs/$long.log"; fail "case 3: the killed attempt ended otherwise than by SIGKILL"; }
fingerprint "slurm3/runs/$short" > short-before.txt
"$bin" sweep c3.toml --out slurm3 --profile profile > c3b.log 2>&1 || { cat c3b.log; fail "case 3: second sweep failed"; }
fingerprint "slurm3/runs/$short" | diff short-before.txt - || fail "case 3: the finished run was touched"
[ "$(grep -c 'has been submitted with SLURM jobid' c3b.log)" -eq 1 ] || fail "case 3: second sweep did not submit exactly one job"
grep -q "^== .* resume runs/$long (Slurm job $(job_ids slurm3 "$long" | tail -n 1))$" "slurm3/logs/$long.log" ||
  { cat "slurm3/logs/$long.log"; fail "case 3: not resumed in a new job"; }
[ "$(job_ids slurm3 "$long" | tail -n 1)" != "$killed" ] || fail "case 3: no new job"
/usr/bin/python3 - "slurm3/runs/$long/run.json" <<'PY' || fail "case 3: not resumed from a checkpoint"
import json, sys
inv = json.load(open(sys.argv[1]))["invocations"]
assert inv[-1]["status"] == "done" and inv[-1]["start_step"] > 0, inv[-1]
print("  resumed at step", inv[-1]["start_step"], "of", inv[-1]["end_step"])
PY
"$bin" run "slurm3/runs/$long/scene.toml" --out ref3 --threads 1 --quiet
same_outputs "slurm3/runs/$long" ref3 || fail "case 3: resumed run differs from an uninterrupted one"

echo "== case 4: a point that cannot start (exit 2); the others finish"
printf 'base = "scene32.toml"\n\n[sweep]\n"system.n" = [32, 8, 48]\n' > c4.toml
set +e
"$bin" sweep c4.toml --out slurm4 --profile profile > c4.log 2>&1
code=$?
set -e
[ "$code" -ne 0 ] || { cat c4.log; fail "case 4: sweep with a bad point exited 0"; }
grep -q "^spheroshear: run n=8 failed (exit 2, bad input): error: system.n: box .* is smaller than twice the neighbor reach" c4.log ||
  { cat c4.log; fail "case 4: the sweep did not name the point and the reason"; }
grep -q "^spheroshear: snakemake failed (exit 1); 1 of 3 runs failed" c4.log || { tail c4.log; fail "case 4: summary line"; }
for r in n=32 n=48; do [ -f "slurm4/runs/$r/summary.json" ] || fail "case 4: $r did not finish"; done
[ ! -e slurm4/runs/n=8/summary.json ] && [ ! -e slurm4/sweep.csv ] || fail "case 4: a bad point produced results"
for id in $(job_ids slurm4 n=8); do
  [ "$(job_field "$id" JobState)" = FAILED ] || fail "case 4: job $id of n=8 is $(job_field "$id" JobState)"
done
[ "$(grep -c '^== .* exit 2$' slurm4/logs/n=8.log)" -ge 1 ] || fail "case 4: no exit 2 in the log of n=8"
echo "  n=8: $(job_ids slurm4 n=8 | wc -l) jobs (restart-times), each exit 2; n=32, n=48 done"

echo "== Slurm's record of the jobs (JobCompType=jobcomp/filetxt)"
sed -E 's/ (UserId|GroupId|NodeCnt|ReservationName|Tres|Account|QOS|WcKey|Cluster|SubmitTime|EligibleTime|DerivedExitCode|WorkDir)=[^ ]*//g' \
  "$cluster_dir/log/jobcomp.log"
echo "PASS"
