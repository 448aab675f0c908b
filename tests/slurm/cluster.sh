# A private one-node Slurm cluster for a test, sourced by tests/slurm/*.sh
# (docs/operations.md, "Tests").
#
#   . tests/slurm/cluster.sh
#   cluster_start DIR     # munged, slurmctld, slurmd; returns when the node is idle
#   ...                   # sbatch, scontrol, srun, squeue use it (SLURM_CONF)
#   cluster_stop          # every daemon it started, by the pid it recorded
#
# Everything lives under DIR (whose parents munged wants enterable by all): munge key and socket, slurm.conf, state, spool
# and log directories. Slurm 22.05 binds its daemons' ports to every address,
# so the caller runs in a network namespace of its own whose only interface
# is the loopback (cluster_enter_netns); the ports are picked free at run time.
# Accounting is off (no slurmdbd): sacct fails, and Snakemake's Slurm executor
# falls back to `scontrol show job`, which sees a job for MinJobAge seconds
# after it ends.

cluster_dir=""
cluster_pids=()

cluster_log() { echo "cluster: $*" >&2; }

# Re-executes the calling script ("$0" "$@") as the first process of new
# network, PID and mount namespaces (root only): the loopback is the only
# interface, and when that process ends, however it ends (a ctest timeout's
# SIGKILL included), the kernel kills every daemon still running in them.
cluster_enter_netns() {
  if [ -n "${SPHEROSHEAR_SLURM_NETNS:-}" ]; then
    # A second loopback address: glibc's getaddrinfo(AI_ADDRCONFIG), which
    # slurmd uses for its listening socket, finds no IPv4 address when
    # 127.0.0.1 is the only one.
    ip link set lo up && ip addr add 127.0.0.2/8 dev lo ||
      { cluster_log "cannot set up the loopback interface"; return 1; }
    return 0
  fi
  SPHEROSHEAR_SLURM_NETNS=1 exec unshare --net --pid --fork --mount-proc --kill-child bash "$0" "$@"
}

cluster_free_port() {
  /usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

# Waits up to $2 seconds for the command $1 (a string for eval) to succeed.
cluster_wait_for() {
  local deadline=$((SECONDS + $2))
  until eval "$1" >/dev/null 2>&1; do
    [ "$SECONDS" -lt "$deadline" ] || return 1
    sleep 0.5
  done
}

cluster_start() {
  cluster_dir="$1"
  local d="$cluster_dir" host ctld_port slurmd_port node cpus mem
  mkdir -p "$d/munge" "$d/etc" "$d/state" "$d/spool" "$d/log" "$d/run"
  # munged refuses a socket directory others cannot enter and a key others can read.
  chmod 755 "$d" "$d/munge"
  dd if=/dev/urandom of="$d/munge/munge.key" bs=1024 count=1 status=none
  chmod 600 "$d/munge/munge.key"
  munged --socket="$d/munge/munge.socket" --key-file="$d/munge/munge.key" \
    --pid-file="$d/munge/munged.pid" --log-file="$d/munge/munged.log" --seed-file="$d/munge/munged.seed" ||
    { cat "$d/munge/munged.log" >&2; return 1; }
  cluster_pids+=("$(cat "$d/munge/munged.pid")")

  host="$(hostname -s)"
  ctld_port="$(cluster_free_port)"
  slurmd_port="$(cluster_free_port)"
  while [ "$slurmd_port" = "$ctld_port" ]; do slurmd_port="$(cluster_free_port)"; done
  # The node as slurmd sees it (sockets, cores, threads), with at most 8 GB
  # of its memory for the jobs' --mem.
  node="$(slurmd -C | head -n 1)"
  cpus="$(sed -n 's/.* CPUs=\([0-9]*\).*/\1/p' <<< "$node")"
  mem="$(sed -n 's/.* RealMemory=\([0-9]*\).*/\1/p' <<< "$node")"
  [ "$mem" -le 8000 ] || mem=8000
  node="$(sed -e "s/^NodeName=[^ ]*/NodeName=$host NodeAddr=127.0.0.1/" -e "s/RealMemory=[0-9]*/RealMemory=$mem/" <<< "$node")"
  cat > "$d/etc/slurm.conf" <<EOF
ClusterName=spheroshear-test
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$d/munge/munge.socket
StateSaveLocation=$d/state
SlurmdSpoolDir=$d/spool
SlurmctldPidFile=$d/run/slurmctld.pid
SlurmdPidFile=$d/run/slurmd.pid
SlurmctldLogFile=$d/log/slurmctld.log
SlurmdLogFile=$d/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$d/log/jobcomp.log
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
MinJobAge=900
KillWait=10
InactiveLimit=0
$node State=UNKNOWN
PartitionName=sweeptest Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  export SLURM_CONF="$d/etc/slurm.conf"
  cluster_log "slurm.conf: $SLURM_CONF (slurmctld on 127.0.0.1:$ctld_port, slurmd on 127.0.0.1:$slurmd_port)"
  slurmctld -i || { cat "$d/log/slurmctld.log" >&2; return 1; }
  cluster_wait_for "[ -s '$d/run/slurmctld.pid' ]" 30 || { cat "$d/log/slurmctld.log" >&2; return 1; }
  cluster_pids+=("$(cat "$d/run/slurmctld.pid")")
  slurmd || { cat "$d/log/slurmd.log" >&2; return 1; }
  cluster_wait_for "[ -s '$d/run/slurmd.pid' ]" 30 || { cat "$d/log/slurmd.log" >&2; return 1; }
  cluster_pids+=("$(cat "$d/run/slurmd.pid")")
  if ! cluster_wait_for "sinfo -h -N -o %T | grep -qx idle" 60; then
    sinfo -N -l >&2 || true
    tail -n 30 "$d/log/slurmctld.log" "$d/log/slurmd.log" >&2
    return 1
  fi
  cluster_log "node $host idle ($cpus CPUs, $mem MB), partition sweeptest"
}

# Stops the daemons in reverse order of start (TERM, then KILL after 10 s)
# and fails when one is still alive.
cluster_stop() {
  local i pid alive=0
  for ((i = ${#cluster_pids[@]} - 1; i >= 0; i--)); do
    pid="${cluster_pids[i]}"
    kill -TERM "$pid" 2>/dev/null || continue
    for _ in $(seq 1 20); do kill -0 "$pid" 2>/dev/null || break; sleep 0.5; done
    if kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid" 2>/dev/null || true; sleep 0.5; fi
  done
  for pid in "${cluster_pids[@]}"; do
    if kill -0 "$pid" 2>/dev/null; then cluster_log "daemon $pid survived"; alive=1; fi
  done
  cluster_pids=()
  return "$alive"
}
