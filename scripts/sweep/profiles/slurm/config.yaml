# Snakemake 7 profile for spheroshear sweeps on a Slurm cluster
# (docs/operations.md, "On a Slurm cluster"). Use it with
#
#   spheroshear sweep SWEEP.toml --out DIR --profile share/spheroshear/scripts/sweep/profiles/slurm
#
# or copy this directory and edit the copy. It uses Snakemake's built-in
# Slurm executor (snakemake >= 7.19, `--slurm`): every run is one sbatch job
# of one task on one CPU (`spheroshear run/resume --threads 1`); the
# aggregate step runs where `spheroshear sweep` runs (a login node, or an
# allocation of its own). DIR and the installed spheroshear must be on a file
# system that the compute nodes share, and snakemake must be installed there
# too (the job runs `python3 -m snakemake` to execute its step).
#
# Change slurm_partition to yours, and runtime (minutes) and mem_mb to what
# one run needs. A job that nears its time limit gets SIGTERM (slurm_extra's
# --signal, here 300 s before it), its run writes a checkpoint and exits 130,
# the job fails, and Snakemake submits it again (restart-times): the new job
# resumes from the checkpoint. restart-times bounds the jobs per run beyond
# the first: a run needing k time limits' worth needs restart-times >= k - 1
# (or run the sweep again: finished runs are kept).
#
# The account: without slurm_account, sbatch uses your default account. A
# slurm_account is checked with `sacctmgr` (Snakemake 7.21), which needs the
# cluster's accounting database (slurmdbd); where there is none, give the
# account as an sbatch option in slurm_extra instead: '--account NAME'.
# slurm_extra is split at '=' by Snakemake's resource parser: write sbatch
# options with a space, never "--opt=value".
slurm: true
jobs: 100                     # sbatch jobs queued or running at a time
latency-wait: 60              # seconds to wait for outputs to appear on the shared file system
max-jobs-per-second: 5
max-status-checks-per-second: 1
restart-times: 3              # resubmissions of a failed job (time limit reached: resumes)
default-resources:
  - "slurm_partition='CHANGE_ME'"
  - "runtime=120"             # minutes per job (sbatch -t)
  - "mem_mb=1000"             # sbatch --mem
  - "slurm_extra='--signal TERM@300'"   # further sbatch options, e.g. '--signal TERM@300 --qos short'
  # - "slurm_account='NAME'"  # checked with sacctmgr: clusters with accounting only
