#!/usr/bin/env bash
# A private single-node Slurm cluster on this machine, for CI and for trying
# the job-array campaign (docs/scale-out.md): munged, slurmctld and slurmd,
# every file under DIR, configured for this machine's CPUs, run as the
# current user (root in CI). Needs Debian's slurm-wlm and munge.
#
#   scale/slurm/cluster.sh start DIR    # then: export SLURM_CONF=DIR/slurm.conf
#   scale/slurm/cluster.sh stop DIR
#
# Ports: SLURM_PORT (default 16817) for slurmctld and SLURM_PORT+1 for slurmd.
set -euo pipefail
action=${1:-}
dir=${2:-}
if [ -z "$action" ] || [ -z "$dir" ]; then
  echo "usage: $0 start|stop DIR" >&2
  exit 2
fi
port=${SLURM_PORT:-16817}
stop() {
  for pidfile in "$dir/slurmd.pid" "$dir/slurmctld.pid" "$dir/munge/munged.pid"; do
    if [ -s "$pidfile" ]; then
      kill "$(cat "$pidfile")" 2>/dev/null || true
    fi
  done
}
case $action in
  stop)
    stop
    exit 0
    ;;
  start) ;;
  *)
    echo "$0: unknown action '$action': expected start or stop" >&2
    exit 2
    ;;
esac
for tool in munged mungekey slurmctld slurmd sbatch sinfo; do
  command -v "$tool" >/dev/null || { echo "$0: $tool not found: apt-get install slurm-wlm munge" >&2; exit 2; }
done
mkdir -p "$dir/state" "$dir/spool" "$dir/munge"
dir=$(cd "$dir" && pwd)
host=$(hostname -s)
user=$(id -un)
cpus=$(nproc)
[ -f "$dir/munge/munge.key" ] || mungekey --create --keyfile "$dir/munge/munge.key"
chmod 600 "$dir/munge/munge.key"
munged --force --key-file "$dir/munge/munge.key" --socket "$dir/munge/munge.socket" \
  --pid-file "$dir/munge/munged.pid" --log-file "$dir/munge/munged.log" --seed-file "$dir/munge/munged.seed"
cat > "$dir/slurm.conf" <<CONF
# Written by scale/slurm/cluster.sh: one node, this machine, $cpus CPUs.
ClusterName=twin
SlurmctldHost=$host
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=twin Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$dir/slurm.conf
slurmctld
slurmd
# Up when the node is idle.
for _ in $(seq 1 60); do
  if sinfo -h -o '%t' 2>/dev/null | grep -qx idle; then
    echo "slurm: one node ($host, $cpus CPUs) up; export SLURM_CONF=$dir/slurm.conf"
    exit 0
  fi
  sleep 0.5
done
echo "$0: the node did not come up; logs in $dir" >&2
tail -n 20 "$dir/slurmctld.log" "$dir/slurmd.log" >&2 || true
stop
exit 1
