#!/usr/bin/env bash
# Runs a --quick grid through a real one-node Slurm on this machine and compares the merged result
# with the single-process run: installs slurm-wlm and munge from Debian's packages if missing,
# starts munged, slurmctld and slurmd on localhost with a minimal slurm.conf generated here (state,
# spool and logs in a temporary folder), runs `experiments plan grid --quick --slurm`, submits it
# with the plan's submit.sh (a job array, then the merge job with --dependency=afterok), waits for
# the queue to drain, and checks config.json and metrics.csv byte for byte. Stops the daemons it
# started. Needs root (apt-get, the daemons).
#
# Usage: scripts/slurm-local.sh [path/to/experiments]   (default: target/release/experiments)
# Environment: SLURM_LOCAL_TIMEOUT (seconds to wait for the jobs, default 600), KEEP=1 keeps the
# temporary folder.
#
# Tried on the development machine (Debian 12 container, root, 2 shared cores, Slurm 22.05.8 and
# munge 0.5.15 from Debian's packages; four runs): the daemons came up within 2 s, the 12 array
# tasks and the merge job drained the queue 14-23 s after submit.sh, 18-26 s for the whole script
# (package installation not counted), and the merged metrics.csv equalled the single-process run's
# each time.
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/.." && pwd)
EXP=${1:-$ROOT/target/release/experiments}
EXP=$(cd "$(dirname "$EXP")" && pwd)/$(basename "$EXP")
TIMEOUT=${SLURM_LOCAL_TIMEOUT:-600}
[ -x "$EXP" ] || { echo "no executable $EXP: cargo build --release -p experiments" >&2; exit 2; }
[ "$(id -u)" -eq 0 ] || { echo "run as root (it installs packages and starts daemons)" >&2; exit 2; }

start=$SECONDS
if ! command -v slurmctld >/dev/null 2>&1 || ! command -v munged >/dev/null 2>&1; then
  echo "== installing slurm-wlm and munge"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi

WORK=$(mktemp -d /tmp/slurm-local.XXXXXX)
mkdir -p "$WORK/state" "$WORK/spool" "$WORK/log" "$WORK/etc"
PIDS=()
cleanup() {
  for pid in "${PIDS[@]}"; do kill "$pid" 2>/dev/null || true; done
  # Wait (at most 10 s each) until they are gone; munged is not a child of this shell.
  for pid in "${PIDS[@]}"; do
    for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  done
  if [ "${KEEP:-0}" = 1 ]; then echo "kept $WORK"; else rm -rf "$WORK"; fi
}
trap cleanup EXIT

echo "== munge"
if ! munge -n >/dev/null 2>&1; then
  [ -s /etc/munge/munge.key ] || { mungekey --create 2>/dev/null || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null; }
  chown munge:munge /etc/munge/munge.key 2>/dev/null || true
  chmod 400 /etc/munge/munge.key
  mkdir -p /run/munge /var/log/munge /var/lib/munge
  chown munge:munge /run/munge /var/log/munge /var/lib/munge 2>/dev/null || true
  # munged daemonises itself; its pid file says which process to stop at the end.
  runuser -u munge -- /usr/sbin/munged --pid-file=/run/munge/munged.pid >"$WORK/log/munged.out" 2>&1
  for _ in $(seq 50); do munge -n >/dev/null 2>&1 && break; sleep 0.2; done
  PIDS+=("$(cat /run/munge/munged.pid)")
fi
munge -n | unmunge >/dev/null

echo "== slurm.conf"
HOST=$(hostname -s)
# The node's real CPU layout, as slurmd sees it (a node configured larger than it is is drained).
NODE=$(slurmd -C | head -n 1)
cat >"$WORK/etc/slurm.conf" <<EOF
ClusterName=morl-local
SlurmctldHost=$HOST
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
StateSaveLocation=$WORK/state
SlurmdSpoolDir=$WORK/spool
SlurmctldPidFile=$WORK/slurmctld.pid
SlurmdPidFile=$WORK/slurmd.pid
SlurmctldLogFile=$WORK/log/slurmctld.log
SlurmdLogFile=$WORK/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
$NODE NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=local Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$WORK/etc/slurm.conf

echo "== slurmctld, slurmd"
slurmctld -D -f "$SLURM_CONF" >"$WORK/log/slurmctld.out" 2>&1 &
PIDS+=($!)
slurmd -D -f "$SLURM_CONF" >"$WORK/log/slurmd.out" 2>&1 &
PIDS+=($!)
up=0
for _ in $(seq 120); do
  state=$(sinfo -h -o %T 2>/dev/null | head -n 1 || true)
  if [ "$state" = idle ]; then up=1; break; fi
  sleep 0.5
done
if [ "$up" != 1 ]; then
  echo "the node did not become idle (state: ${state:-none}); logs:" >&2
  tail -n 20 "$WORK"/log/* >&2 || true
  exit 1
fi
echo "-- Slurm up after $((SECONDS - start)) s: $(sinfo -h -o '%P %D %T %c')"

echo "== single-process --quick grid"
"$EXP" grid --quick --threads 1 --out "$WORK/whole" >/dev/null

echo "== plan --slurm, submit.sh"
"$EXP" plan grid --quick --threads 1 --slurm --out "$WORK/planned" >/dev/null
submitted=$SECONDS
"$WORK/planned/submit.sh"
while [ -n "$(squeue -h 2>/dev/null)" ]; do
  if [ $((SECONDS - submitted)) -gt "$TIMEOUT" ]; then
    echo "the jobs did not finish in $TIMEOUT s:" >&2
    squeue >&2 || true
    exit 1
  fi
  sleep 1
done
echo "-- queue empty $((SECONDS - submitted)) s after submitting"
if [ ! -f "$WORK/planned/metrics.csv" ]; then
  echo "the merge did not run; Slurm logs:" >&2
  tail -n 20 "$WORK"/planned/logs/* "$WORK"/log/* >&2 || true
  exit 1
fi
cmp "$WORK/whole/config.json" "$WORK/planned/config.json"
cmp "$WORK/whole/metrics.csv" "$WORK/planned/metrics.csv"
echo "== the Slurm run equals the single-process run (metrics.csv byte for byte); $((SECONDS - start)) s in all"
