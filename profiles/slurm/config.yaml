# Run the workflow's jobs on a SLURM cluster (snakemake-executor-plugin-slurm, in the
# project's `cluster` extra: pip install -e '.[cluster]'):
#
#   snakemake --profile profiles/slurm --config capture=PATH
#
# Snakemake runs on the login node and submits one SLURM job per rule job (the localrules,
# the bookkeeping, run there); each job's threads, mem_mb and runtime (minutes) come from
# the rules (measured, see docs/cluster.md). Edit slurm_partition for your cluster.
executor: slurm
jobs: 100                 # SLURM jobs queued or running at once
# Outputs are written on a compute node and checked on the login node: on a shared
# filesystem (NFS, Lustre) a new file may take a while to show up there.
latency-wait: 60
default-resources:
  slurm_partition: batch  # your cluster's partition (`sinfo -s` lists them)
  # For a rule that declares nothing (every rule of this workflow declares both).
  mem_mb: 2000
  runtime: 30
# One SLURM job per chunk of frames runs its fit, regenerate and score jobs one after the
# other: three short jobs would each pay the scheduler's start-up (docs/cluster.md).
groups:
  - fit=chunk
  - regenerate=chunk
  - score=chunk
# A job that dies with its node (or is preempted) is tried once more before the run fails.
retries: 1
# Jobs that do not depend on a failed one go on; the failed one's log is printed.
keep-going: true
# Without a SLURM accounting database (slurmdbd), sacct cannot answer the executor's
# status checks; add `slurm-status-command: squeue` here for such a cluster.
