"""Check that a Snakemake run through the SLURM executor ran every non-local job in SLURM.

Reads Snakemake's log (its "rule NAME:" and "checkpoint NAME:" blocks, "local" ones
apart, group jobs' indented members, and the SLURM job id of each submission), asks
squeue (the job's rule is in its comment) and sacct on the job completion log (state and
exit code) about the run's jobs, prints one table of them and exits 1 unless every
non-local Snakemake job was submitted once, alone or in a group, and every SLURM job of
the run completed with exit code 0. Used by slurm_e2e.sh, with the cluster still up.
"""

import argparse
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

RUN_ID = re.compile(r"^SLURM run ID: (\S+)$", re.M)
GROUP = re.compile(r"Group job (\w+) \(jobs in lexicogr\. order\):$")
JOB = re.compile(r"^( *)(local)?(?:rule|checkpoint) (\w+):$")
FIELD = re.compile(r"^ +(jobid|wildcards): (.*)$")
SUBMITTED = re.compile(r"^Job (\S+) has been submitted with SLURM jobid (\d+) ")


def parse_log(text: str):
    """Snakemake's jobs and submissions: ([{"rule", "jobid", "wildcards", "local",
    "group"}], {SLURM job id: [the Snakemake jobs it ran]}). A group job's members are
    the indented blocks after its header; its submission names the group, not a job."""
    jobs, groups, submitted = [], [], {}
    for line in text.splitlines():
        if (match := GROUP.search(line)):
            groups.append({"name": match.group(1), "members": [], "open": True})
        elif (match := JOB.match(line)):
            indent, local, rule = match.groups()
            group = groups[-1] if indent and groups and groups[-1]["open"] else None
            jobs.append({"rule": rule, "jobid": None, "wildcards": "", "local": bool(local),
                         "group": group["name"] if group else None})
            if group:
                group["members"].append(jobs[-1])
        elif (match := FIELD.match(line)) and jobs:
            jobs[-1][match.group(1)] = match.group(2)
        elif (match := SUBMITTED.match(line)):
            ident, slurm_id = match.groups()
            if ident.isdigit():
                ran = [j for j in jobs if j["jobid"] == ident and not j["group"]][-1:]
            else:  # a group: the first whose submission has not been seen
                group = next((g for g in groups if g["open"]), None)
                ran = group["members"] if group else []
                if group:
                    group["open"] = False
            submitted[slurm_id] = ran
    return jobs, submitted


def slurm_table(command: list[str], fields: list[str]) -> dict[str, dict[str, str]]:
    """Rows of a SLURM listing printed with "|" between fields, by job id (first field)."""
    out = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    rows = [dict(zip(fields, line.split("|"))) for line in out.splitlines() if line]
    return {row[fields[0]]: row for row in rows}


def main(args) -> int:
    log = args.log.read_text()
    run_ids = RUN_ID.findall(log)
    if len(run_ids) != 1:
        print(f"{args.log}: {len(run_ids)} SLURM run IDs, expected 1", file=sys.stderr)
        return 1
    run_id = run_ids[0]
    jobs, submitted = parse_log(log)
    queue = slurm_table(
        ["squeue", "--states=all", "--noheader", f"--name={run_id}",
         "--format=%i|%k|%T|%C|%m"], ["id", "comment", "queue_state", "cpus", "mem"])
    done = slurm_table(
        ["sacct", "--completion", "--noheader", "--parsable2", f"--name={run_id}",
         "--format=JobID,State,ExitCode,Elapsed,NodeList"],
        ["id", "state", "exit", "elapsed", "node"])

    problems = []
    in_slurm = [id(j) for ran in submitted.values() for j in ran]
    for job in jobs:
        if not job["local"] and in_slurm.count(id(job)) != 1:
            problems.append(f"Snakemake job {job['jobid']} ({job['rule']}) was submitted "
                            f"{in_slurm.count(id(job))} times, not once")
    if set(queue) != set(submitted):
        problems.append(f"squeue lists jobs {sorted(queue)} for this run, Snakemake "
                        f"submitted {sorted(submitted)}")
    rows = []
    for slurm_id, ran in submitted.items():
        q, d = queue.get(slurm_id), done.get(slurm_id)
        if q is None or d is None:
            problems.append(f"SLURM job {slurm_id}: not listed by "
                            f"{'squeue' if q is None else 'sacct --completion'}")
            continue
        if not ran:
            problems.append(f"SLURM job {slurm_id}: no Snakemake job in the log")
        rules = "+".join(j["rule"] for j in ran)
        if len(ran) == 1 and not q["comment"].startswith(f"rule_{ran[0]['rule']}"):
            problems.append(f"SLURM job {slurm_id}: comment {q['comment']!r}, but Snakemake "
                            f"submitted it for {rules}")
        if d["state"] != "COMPLETED" or d["exit"] != "0:0":
            problems.append(f"SLURM job {slurm_id} ({rules}): {d['state']}, exit {d['exit']}")
        wildcards = ",".join(dict.fromkeys(j["wildcards"] for j in ran if j["wildcards"]))
        rows.append([slurm_id, rules, wildcards, d["state"], d["exit"], d["elapsed"],
                     q["cpus"], q["mem"], d["node"]])

    header = ["jobid", "rule", "wildcards", "state", "exit", "elapsed", "cpus", "mem",
              "node"]
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]
    print(f"SLURM jobs of run {run_id} (squeue and sacct --completion):")
    for row in [header] + rows:
        print("  ".join(str(v).ljust(w) for v, w in zip(row, widths)).rstrip())
    local = Counter(j["rule"] for j in jobs if j["local"])
    print(f"local rules (run by Snakemake itself): "
          f"{', '.join(f'{n} x{c}' for n, c in sorted(local.items())) or 'none'}")
    for problem in problems:
        print(f"FAIL: {problem}", file=sys.stderr)
    if not problems:
        remote = sum(not j["local"] for j in jobs)
        print(f"{len(rows)} SLURM jobs ran the {remote} non-local Snakemake jobs; all "
              f"completed with exit 0")
    return 1 if problems else 0


parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("--log", required=True, type=Path, help="Snakemake's output")

if __name__ == "__main__":
    sys.exit(main(parser.parse_args()))
