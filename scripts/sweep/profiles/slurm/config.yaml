# Snakemake 7 profile for spheroshear sweeps on a Slurm cluster
# (docs/operations.md, "Sweeps"). Use it with
#
#   spheroshear sweep SWEEP.toml --out DIR --profile scripts/sweep/profiles/slurm
#
# or copy this directory and edit the copy. It uses Snakemake's built-in
# Slurm executor (snakemake >= 7.19, `--slurm`): every run is one sbatch job
# of one task on one CPU (`spheroshear run/resume --threads 1`); the
# aggregate step runs where `spheroshear sweep` runs (a login node, or an
# allocation of its own). DIR, the spheroshear binary and scripts/ must be on
# a file system that the compute nodes share, and snakemake must be
# installed there too (the job runs `python3 -m snakemake` to execute its
# step).
#
# Change slurm_account and slurm_partition to yours (or delete them: Snakemake
# then guesses the account with sacctmgr and takes the default partition),
# and runtime (minutes) and mem_mb to what one run needs. A run that hits its
# time limit is sent SIGTERM, writes a checkpoint and exits 130; the next
# `spheroshear sweep` with the same arguments resumes it from there.
slurm: true
jobs: 100                     # sbatch jobs queued or running at a time
latency-wait: 60              # seconds to wait for outputs to appear on the shared file system
max-jobs-per-second: 5
max-status-checks-per-second: 1
default-resources:
  - "slurm_account='CHANGE_ME'"
  - "slurm_partition='CHANGE_ME'"
  - "runtime=120"             # minutes per job (sbatch -t)
  - "mem_mb=1000"             # sbatch --mem
  # - "slurm_extra='--qos=short'"   # any further sbatch options
