# The workflow profile: Snakemake applies it to every run of this Snakefile (the folder
# profiles/default beside it), local or not; a command-line option overrides it, and
# `--workflow-profile none` turns it off. A cluster profile goes on top of it with
# --profile (profiles/slurm).
cores: all                # a local run uses the machine; each rule's threads bound a job
show-failed-logs: true    # print a failed job's log file on the terminal, not only its path
rerun-incomplete: true    # outputs of a job that was killed are redone, not trusted
printshellcmds: false     # the stage commands are long; `snakemake -p` shows them
