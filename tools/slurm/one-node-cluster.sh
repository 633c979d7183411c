#!/usr/bin/env bash
# A one-node Slurm cluster in a directory of its own, for trying and testing
# `ibo optimize --objective-cmd "srun ..." --workers N` on one machine (Debian's slurmctld,
# slurmd, slurm-client and munge; needs root). Its daemons talk over 127.0.0.1, ports 6917-6918.
# In a network namespace with only 127.0.0.1, Slurm's address lookup (getaddrinfo with
# AI_ADDRCONFIG) finds no address: scripts/slurm-test.sh adds 10.254.0.1/32 to lo there first.
#
#   tools/slurm/one-node-cluster.sh start DIR [CPUS]   # writes DIR/slurm.conf, starts the daemons
#   export SLURM_CONF=DIR/slurm.conf                   # then srun, sinfo, squeue use it
#   tools/slurm/one-node-cluster.sh stop DIR
set -euo pipefail
action=${1:?usage: one-node-cluster.sh start|stop DIR [CPUS]}
dir=$(realpath -m "${2:?usage: one-node-cluster.sh start|stop DIR [CPUS]}")
cpus=${3:-4}
node=$(hostname -s)

stop() {
    local pids=() pid
    for pidfile in "$dir/slurmd.pid" "$dir/slurmctld.pid" "$dir/munge/munged.pid"; do
        if [ -f "$pidfile" ]; then
            pid=$(cat "$pidfile")
            if kill "$pid" 2>/dev/null; then pids+=("$pid"); fi
        fi
    done
    # The daemons write their state while they shut down: wait for them to exit (10 s each at
    # most, then SIGKILL), so that the caller can remove DIR.
    for pid in "${pids[@]}"; do
        for _ in $(seq 100); do
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.1
        done
        kill -9 "$pid" 2>/dev/null || true
    done
}

case "$action" in
stop)
    stop
    exit 0
    ;;
start) ;;
*)
    echo "one-node-cluster.sh: unknown action '$action' (start or stop)" >&2
    exit 2
    ;;
esac

for tool in slurmctld slurmd srun munged; do
    command -v "$tool" >/dev/null || {
        echo "one-node-cluster.sh: $tool is missing: apt-get install slurmctld slurmd slurm-client munge" >&2
        exit 1
    }
done
mkdir -p "$dir/state" "$dir/spool" "$dir/munge"
chmod 755 "$dir"  # munged runs as munge and must reach its socket directory
chown munge: "$dir/munge"
[ -f /etc/munge/munge.key ] || { echo "one-node-cluster.sh: /etc/munge/munge.key is missing" >&2; exit 1; }
runuser -u munge -- munged --socket="$dir/munge/munge.socket" --pid-file="$dir/munge/munged.pid" \
    --log-file="$dir/munge/munged.log" --seed-file="$dir/munge/munged.seed" --force
cat >"$dir/slurm.conf" <<CONF
ClusterName=ibo-one-node
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=6917
SlurmdPort=6918
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
SlurmdParameters=config_overrides
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=local Nodes=ALL Default=YES MaxTime=INFINITE State=UP OverSubscribe=YES
CONF
export SLURM_CONF="$dir/slurm.conf"
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 100); do
    if timeout 5 sinfo -h -o %T 2>/dev/null | grep -q idle; then
        echo "one-node Slurm cluster up: export SLURM_CONF=$SLURM_CONF"
        exit 0
    fi
    sleep 0.2
done
echo "one-node-cluster.sh: the node did not become idle within 20 s; logs in $dir" >&2
sinfo >&2 || true
tail -n 20 "$dir/slurmctld.log" "$dir/slurmd.log" >&2 || true
stop
exit 1
