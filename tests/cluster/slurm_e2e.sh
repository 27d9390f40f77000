#!/usr/bin/env bash
# End-to-end test of profiles/slurm against a real SLURM: one node on this machine.
#
#   bash tests/cluster/slurm_e2e.sh [SNAKEMAKE OPTIONS]   # e.g. --config capture=PATH
#
# Installs Debian's slurm-wlm and munge if they are missing (needs root) and the
# executor plugin into the project's venv if it is missing, starts munged, slurmctld and
# slurmd with every file under a fresh temporary folder, runs the workflow (the synthetic
# capture unless the options say otherwise) with --profile profiles/slurm, checks that
# every job Snakemake ran as a non-local rule was a SLURM job that completed (squeue, and
# sacct on the completion log), prints that job table, stops every daemon it started and
# exits 0. Nothing outside the temporary folder is written but the installs and, while
# the test runs, a link at /etc/slurm/slurm.conf. Environment:
#   PYTHON       interpreter with cagetrack installed [REPO/.venv/bin/python]
#   KEEP=1       keep the temporary folder (results, logs, daemon logs)
#   CTLD_PORT, SLURMD_PORT   ports of the two daemons [16817, 16818]
set -euo pipefail

REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
PYTHON=${PYTHON:-$REPO/.venv/bin/python}
CTLD_PORT=${CTLD_PORT:-16817}
SLURMD_PORT=${SLURMD_PORT:-16818}
NODE=node1

say() { printf 'slurm_e2e: %s\n' "$*"; }
fail() { printf 'slurm_e2e: FAIL: %s\n' "$*" >&2; exit 1; }
elapsed() { awk -v t0="$1" -v t1="$(date +%s.%N)" 'BEGIN { printf "%.1f", t1 - t0 }'; }

# --- installs --------------------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
        || ! command -v munged >/dev/null; then
    [ "$(id -u)" = 0 ] || fail "slurm-wlm and munge are missing and installing them needs root"
    say "installing slurm-wlm and munge (Debian)"
    export DEBIAN_FRONTEND=noninteractive
    # Another apt run (a peer's) may hold the lock for a while: wait for it.
    apt-get update -qq -o DPkg::Lock::Timeout=300
    apt-get install -y -qq -o DPkg::Lock::Timeout=300 slurm-wlm munge >/dev/null
fi
[ -x "$PYTHON" ] || fail "$PYTHON: not found (make the venv: python3 -m venv .venv; .venv/bin/pip install -e '.[cluster]')"
if ! "$PYTHON" -c "import snakemake_executor_plugin_slurm" 2>/dev/null; then
    # The version pinned in pyproject.toml's cluster extra, not a second copy of it here.
    spec=$("$PYTHON" -c "import sys, tomllib
deps = tomllib.load(open(sys.argv[1], 'rb'))['project']['optional-dependencies']['cluster']
print(*deps)" "$REPO/pyproject.toml")
    say "installing $spec into $PYTHON's environment"
    "$PYTHON" -m pip install --quiet $spec
fi

# --- the cluster -----------------------------------------------------------------------
STATE=$(mktemp -d "${TMPDIR:-/tmp}/cagetrack-slurm.XXXXXX")
PIDS=()
cleanup() {
    local status=$?
    if [ "${LINKED:-0}" = 1 ] && [ "$(readlink "$DEFAULT_CONF")" = "$SLURM_CONF" ]; then
        rm -f "$DEFAULT_CONF"
    fi
    for pid in "${PIDS[@]}"; do kill "$pid" 2>/dev/null || true; done
    for pid in "${PIDS[@]}"; do
        # SIGTERM lets each daemon save its state and exit; wait for it, not forever.
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -9 "$pid" 2>/dev/null || true
    done
    if [ "${KEEP:-0}" = 1 ] || [ "$status" != 0 ]; then
        say "daemon logs, results and Snakemake's log kept in $STATE"
    else
        rm -rf "$STATE"
    fi
    exit "$status"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

for port in "$CTLD_PORT" "$SLURMD_PORT"; do
    if (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null; then
        fail "port $port is taken (another SLURM?): set CTLD_PORT / SLURMD_PORT"
    fi
done

PARTITION=$("$PYTHON" -c "import sys, yaml
print(yaml.safe_load(open(sys.argv[1]))['default-resources']['slurm_partition'])" \
    "$REPO/profiles/slurm/config.yaml")
CPUS=$(nproc)
# What the node offers the scheduler: the machine's memory less 1 GiB for the daemons.
MEMORY_MB=$(awk '/^MemTotal:/ {printf "%d", $2 / 1024 - 1024}' /proc/meminfo)
HOST=$(hostname -s)

mkdir -p "$STATE/munge" "$STATE/ctld" "$STATE/slurmd" "$STATE/work"
chmod 700 "$STATE" "$STATE/munge"
dd if=/dev/urandom of="$STATE/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$STATE/munge/munge.key"
sed -e "s|@STATE@|$STATE|g" -e "s|@HOST@|$HOST|g" -e "s|@NODE@|$NODE|g" \
    -e "s|@CTLD_PORT@|$CTLD_PORT|g" -e "s|@SLURMD_PORT@|$SLURMD_PORT|g" \
    -e "s|@CPUS@|$CPUS|g" -e "s|@MEMORY_MB@|$MEMORY_MB|g" -e "s|@PARTITION@|$PARTITION|g" \
    "$REPO/tests/cluster/slurm.conf.in" > "$STATE/slurm.conf"
# Every SLURM command and daemon reads this one through SLURM_CONF, but the executor's
# job step drops every SLURM_* variable before its srun, which then reads the default
# place: that is a link to it while the test runs (a real cluster's file is left alone).
export SLURM_CONF=$STATE/slurm.conf
DEFAULT_CONF=/etc/slurm/slurm.conf
if [ -e "$DEFAULT_CONF" ] || [ -L "$DEFAULT_CONF" ]; then
    [ -L "$DEFAULT_CONF" ] && [[ "$(readlink "$DEFAULT_CONF")" == */cagetrack-slurm.*/slurm.conf ]] \
        || fail "$DEFAULT_CONF exists: this machine has a SLURM of its own"
    # A link left by a run that was killed (its folder is gone) is replaced.
    [ -e "$DEFAULT_CONF" ] && fail "$DEFAULT_CONF: another run of this test is using it"
fi
mkdir -p "$(dirname "$DEFAULT_CONF")"
ln -sfn "$SLURM_CONF" "$DEFAULT_CONF"
LINKED=1

t0=$(date +%s.%N)
munged --foreground --force --socket="$STATE/munge/munge.socket" \
    --key-file="$STATE/munge/munge.key" --pid-file="$STATE/munge/munged.pid" \
    --log-file="$STATE/munge/munged.log" --seed-file="$STATE/munge/munged.seed" \
    > "$STATE/munge/munged.out" 2>&1 &
PIDS+=($!)
for _ in $(seq 100); do [ -S "$STATE/munge/munge.socket" ] && break; sleep 0.05; done
[ -S "$STATE/munge/munge.socket" ] || fail "munged did not start: $(cat "$STATE/munge/munged.log")"
slurmctld -D -c -f "$SLURM_CONF" > "$STATE/slurmctld.out" 2>&1 &
PIDS+=($!)
slurmd -D -N "$NODE" -f "$SLURM_CONF" > "$STATE/slurmd.out" 2>&1 &
PIDS+=($!)
state=""
for _ in $(seq 300); do
    state=$(sinfo --noheader --nodes="$NODE" --format=%T 2>/dev/null || true)
    [ "$state" = idle ] && break
    sleep 0.1
done
[ "$state" = idle ] || fail "node $NODE is '${state:-unreachable}', not idle: see $STATE/slurmctld.log, $STATE/slurmd.log"
say "munged, slurmctld and slurmd up in $(elapsed "$t0") s: node $NODE, $CPUS CPUs, $MEMORY_MB MB, partition $PARTITION"

# --- the workflow ----------------------------------------------------------------------
# The run's own folder: the checkout stays clean. Status by squeue (no accounting
# database); the first status check after 1 s, not 40, so the test is not mostly waiting.
cd "$REPO"
t0=$(date +%s.%N)
"$PYTHON" -m snakemake --profile profiles/slurm --directory "$STATE/work" \
    --slurm-status-command squeue --slurm-init-seconds-before-status-checks 1 \
    --slurm-no-account "$@" > "$STATE/snakemake.log" 2>&1 \
    || { tail -n 40 "$STATE/snakemake.log" >&2; fail "snakemake failed: $STATE/snakemake.log"; }
say "workflow through SLURM in $(elapsed "$t0") s"
summaries=("$STATE"/work/results/*/summary.json)
[ -s "${summaries[0]}" ] || fail "the run wrote no results/*/summary.json"

# --- the checks ------------------------------------------------------------------------
"$PYTHON" "$REPO/tests/cluster/check_jobs.py" --log "$STATE/snakemake.log"
