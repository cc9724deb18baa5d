#!/usr/bin/env bash
# A real single-node SLURM cluster on this machine, and the quadrotor pipeline through it.
#
# Installs Debian's slurm-wlm and munge when missing (needs root and apt), starts munged,
# slurmctld and slurmd on localhost from a minimal slurm.conf in a temporary folder, runs
# `snakemake --profile profiles/slurm` on a copy of the workflow, checks that every artifact
# is there and the certificate passed, and stops the daemons. Everything it starts is
# stopped by the EXIT trap, also on failure or timeout; the temporary folder is removed.
#
# Usage: tests/cluster/run_slurm.sh [TARGET ...]  (default: the quadrotor's verified.onnx and
#        nominal simulation). Environment: PINSTT_SLURM_TIMEOUT (s, default 420) bounds the
#        snakemake run; PINSTT_SLURM_KEEP=DIR copies the run's artifacts/ to DIR, with its
#        snakemake log, the jobs' SLURM logs (slurm_logs/) and their records (`scontrol show job`:
#        submit, start and end times) in jobs.txt; PINSTT_SLURM_COMPARE=DIR compares each certificate with the one of a local
#        build in DIR (e.g. artifacts): same weights, same checks and margins (provenance times
#        and the tube file's hash, which covers its creation time, differ by design);
#        PINSTT_SLURM_SNAKEMAKE_ARGS adds snakemake arguments (after the targets, so that a
#        list-valued one such as --config a=b ends the command line).
# A failed run prints its log's end and, as '[run_slurm] failed: ...' lines, the failed rules and
# their stages' own messages.
# Exit: 0 passed, 1 failed, 77 skipped (not root, or slurm-wlm/munge cannot be installed).
set -euo pipefail

REPO=$(cd "$(dirname "$0")/../.." && pwd)
export PATH="$PATH:/usr/sbin:/sbin"  # the daemons live in sbin, which a plain user PATH lacks
TIMEOUT=${PINSTT_SLURM_TIMEOUT:-420}
STATE=$(mktemp -d "${TMPDIR:-/tmp}/pinstt-slurm.XXXXXX")
PIDS=()
RUN_PID=

skip() { echo "SKIP: $*" >&2; exit 77; }
log() { echo "[run_slurm] $*" >&2; }

cleanup() {
    local rc=$?
    set +e
    trap '' PIPE  # a closed stdout/stderr (a reader killed with us) must not stop the cleanup
    # the workflow first (it cancels its jobs), then every job still queued or running
    if [ -n "$RUN_PID" ] && kill -0 "$RUN_PID" 2>/dev/null; then
        kill "$RUN_PID" 2>/dev/null
        for _ in $(seq 100); do kill -0 "$RUN_PID" 2>/dev/null || break; sleep 0.2; done
        kill -9 "$RUN_PID" 2>/dev/null
    fi
    if [ -n "${SLURM_CONF:-}" ] && [ ${#PIDS[@]} -gt 1 ]; then
        scancel --quiet --partition=test 2>/dev/null
        for _ in $(seq 50); do
            [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break; sleep 0.2
        done
    fi
    # stop the daemons this script started, by their own pids, newest first
    for (( i=${#PIDS[@]}-1; i>=0; i-- )); do
        kill "${PIDS[$i]}" 2>/dev/null
    done
    for pid in "${PIDS[@]}"; do
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -9 "$pid" 2>/dev/null
    done
    # what the cluster started and left (job steps of a killed slurmd): every process whose
    # environment carries this cluster's SLURM_CONF, except this script
    if [ -n "${SLURM_CONF:-}" ]; then
        for env in /proc/[0-9]*/environ; do
            pid=${env#/proc/}; pid=${pid%/environ}
            [ "$pid" = "$$" ] && continue
            grep -qzx "SLURM_CONF=$SLURM_CONF" "$env" 2>/dev/null && kill -9 "$pid" 2>/dev/null
        done
    fi
    if [ $rc -ne 0 ] && [ $rc -ne 77 ]; then
        for f in "$STATE"/log/*.log; do [ -f "$f" ] && { echo "--- $f"; tail -n 20 "$f"; }; done >&2
        for f in "$STATE"/work/.snakemake/slurm_logs/*/*/*.log; do
            [ -f "$f" ] && { echo "--- $f"; tail -n 20 "$f"; }
        done >&2
    fi
    if [ -n "${LINKED_CONF:-}" ] && [ "$(readlink "$SYSTEM_CONF")" = "$SLURM_CONF" ]; then
        rm -f "$SYSTEM_CONF"
    fi
    rm -rf "$STATE"
    exit $rc
}
trap cleanup EXIT
trap 'exit 143' TERM
trap 'exit 130' INT

[ "$(id -u)" -eq 0 ] || skip "needs root to run munged, slurmctld and slurmd"

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
    command -v apt-get >/dev/null || skip "slurm-wlm/munge missing and no apt-get"
    log "installing slurm-wlm and munge"
    if ! { timeout 300 apt-get update -q && DEBIAN_FRONTEND=noninteractive \
            timeout 300 apt-get install -y -q slurm-wlm munge; } >"$STATE/apt.log" 2>&1; then
        tail -n 5 "$STATE/apt.log" >&2
        skip "apt-get could not install slurm-wlm and munge"
    fi
fi
python -c "import snakemake_executor_plugin_slurm" 2>/dev/null \
    || skip "snakemake-executor-plugin-slurm not installed (pip install -e '.[cluster]')"

free_port() { python -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
HOST=$(hostname -s)
CPUS=$(nproc)
MEM_MB=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 512 ))
CTLD_PORT=$(free_port)
SLURMD_PORT=$(free_port)
mkdir -p "$STATE"/{etc,log,spool/ctld,spool/d,run,work}
chmod 700 "$STATE"

# munge: a fresh key and socket of our own (the system's munged, if any, is left alone)
dd if=/dev/urandom of="$STATE/etc/munge.key" bs=1024 count=1 status=none
chmod 400 "$STATE/etc/munge.key"
MUNGE_SOCKET="$STATE/run/munge.socket"
munged --force --key-file="$STATE/etc/munge.key" --socket="$MUNGE_SOCKET" \
    --pid-file="$STATE/run/munged.pid" --seed-file="$STATE/run/munged.seed" \
    --log-file="$STATE/log/munged.log" --foreground &
PIDS+=($!)
for _ in $(seq 50); do [ -S "$MUNGE_SOCKET" ] && break; sleep 0.1; done
[ -S "$MUNGE_SOCKET" ] || { log "munged did not start"; exit 1; }

cat >"$STATE/etc/slurm.conf" <<EOF
ClusterName=pinstt-test
SlurmctldHost=$HOST(127.0.0.1)
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$MUNGE_SOCKET
CredType=cred/munge
StateSaveLocation=$STATE/spool/ctld
SlurmdSpoolDir=$STATE/spool/d
SlurmctldPidFile=$STATE/run/slurmctld.pid
SlurmdPidFile=$STATE/run/slurmd.pid
SlurmctldLogFile=$STATE/log/slurmctld.log
SlurmdLogFile=$STATE/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
MinJobAge=600
SchedulerParameters=sched_interval=1
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=$MEM_MB State=UNKNOWN
PartitionName=test Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$STATE/etc/slurm.conf"
# the executor's job step (snakemake-executor-plugin-slurm-jobstep) drops SLURM_* variables,
# SLURM_CONF too, before its srun inside the job: that srun reads the default /etc/slurm/slurm.conf,
# as on a real cluster. Link ours there for the run (removed by the cleanup); never replace one.
SYSTEM_CONF=/etc/slurm/slurm.conf
[ -e "$SYSTEM_CONF" ] || [ -L "$SYSTEM_CONF" ] && skip "$SYSTEM_CONF exists (a real cluster here?); not touching it"
mkdir -p /etc/slurm
ln -s "$SLURM_CONF" "$SYSTEM_CONF"
LINKED_CONF=1

slurmctld -D -i -f "$SLURM_CONF" &
PIDS+=($!)
slurmd -D -f "$SLURM_CONF" &
PIDS+=($!)
for _ in $(seq 100); do
    sinfo -h -o '%T' 2>/dev/null | grep -qE '^idle' && break
    sleep 0.2
done
sinfo -h -o '%T' | grep -qE '^idle' || { log "node did not become idle: $(sinfo 2>&1)"; exit 1; }
log "cluster up: $(sinfo -h -o '%P %D %T %c CPUs %m MB')"

# the workflow, on a copy (the checkout's artifacts/ stay untouched); jobs import this checkout's
# pinstt (PYTHONPATH reaches them through sbatch --export=ALL, as a login shell's would)
cd "$REPO"
cp -r workflow config specs profiles "$STATE/work/"
cd "$STATE/work"
export PYTHONPATH="$REPO${PYTHONPATH:+:$PYTHONPATH}"
if [ $# -eq 0 ]; then
    set -- artifacts/quadrotor/verified.onnx artifacts/quadrotor/sim/nominal.mcap
fi
log "snakemake --profile profiles/slurm $* (timeout ${TIMEOUT}s)"
start=$(date +%s.%N)
# shellcheck disable=SC2086
# this cluster keeps no accounting database (sacct has nothing), so job states come from squeue;
# snakemake waits for its jobs on SIGTERM, hence the KILL 20 s after the timeout
# (in the background, so that a TERM or INT to this script is handled at once, not after it)
KEEP_LOGS=${PINSTT_SLURM_KEEP:+--slurm-keep-successful-logs}
timeout -k 20 "$TIMEOUT" snakemake --profile profiles/slurm --slurm-status-command squeue \
    $KEEP_LOGS "$@" ${PINSTT_SLURM_SNAKEMAKE_ARGS:-} >"$STATE/log/snakemake.log" 2>&1 &
RUN_PID=$!
if ! wait "$RUN_PID"; then
    tail -n 40 "$STATE/log/snakemake.log" >&2
    # the failed rules and their stages' own messages (from the logs show-failed-logs prints)
    grep -E '^ *(Error in rule|pinstt [a-z-]+: )' "$STATE/log/snakemake.log" | sed 's/^ */[run_slurm] failed: /' >&2
    exit 1
fi
RUN_PID=
end=$(date +%s.%N)
submitted=$(grep -cE 'has been submitted with SLURM jobid' "$STATE/log/snakemake.log" || true)
[ "$submitted" -gt 0 ] || { log "no job went through sbatch"; exit 1; }
log "$submitted jobs via SLURM; wall $(python -c "print(f'{$end - $start:.1f}')") s"

# every file target exists (a name without a slash is a rule, e.g. sweep); every certificate passed
for target in "$@"; do
    [[ "$target" != */* ]] || [ -e "$target" ] || { log "missing $target"; exit 1; }
done
for cert in $(find artifacts -name certificate.json); do
    python - "$cert" <<'EOF' || exit 1
import json, sys
c = json.load(open(sys.argv[1]))
if not c.get("passed"):
    sys.exit(f"{sys.argv[1]}: certificate did not pass")
print(f"[run_slurm] {sys.argv[1]}: passed, tracking proven: {c.get('tracking', {}).get('proven')}")
EOF
done
pinstt inspect artifacts/quadrotor/verified.onnx >/dev/null 2>&1 \
    || [ ! -e artifacts/quadrotor/verified.onnx ] || { log "pinstt inspect refused verified.onnx"; exit 1; }
if [ -n "${PINSTT_SLURM_COMPARE:-}" ]; then
    for cert in $(cd artifacts && find . -name certificate.json); do
        python - "artifacts/$cert" "$PINSTT_SLURM_COMPARE/$cert" <<'EOF' || exit 1
import json, sys
ours, local = (json.load(open(p)) for p in sys.argv[1:])
differ = [k for k in ours if k not in ("meta", "tube_sha256") and ours[k] != local.get(k)]
if differ:
    sys.exit(f"{sys.argv[1]}: differs from {sys.argv[2]} in {differ}")
print(f"[run_slurm] {sys.argv[1]}: same weights ({ours['weights_sha256'][:12]}), checks and margins as {sys.argv[2]}")
EOF
    done
fi
if [ -n "${PINSTT_SLURM_KEEP:-}" ]; then
    mkdir -p "$PINSTT_SLURM_KEEP" && cp -r artifacts/. "$PINSTT_SLURM_KEEP/"
    cp "$STATE/log/snakemake.log" "$PINSTT_SLURM_KEEP/"
    [ -d .snakemake/slurm_logs ] && cp -r .snakemake/slurm_logs "$PINSTT_SLURM_KEEP/"
    scontrol -o show job >"$PINSTT_SLURM_KEEP/jobs.txt" 2>/dev/null || true
fi
log "passed"
