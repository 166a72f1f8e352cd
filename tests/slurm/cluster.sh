#!/usr/bin/env bash
# A one-node Slurm cluster for jampipe's tests, from Debian's packages
# (slurmctld slurmd slurm-client munge), with everything under one directory.
#
#   tests/slurm/cluster.sh install        apt-get the packages (root; CI does this)
#   tests/slurm/cluster.sh start DIR      write DIR/slurm.conf, start munged, slurmctld and
#                                         slurmd, wait until the node is idle
#   tests/slurm/cluster.sh stop DIR       stop the daemons this script started (their PIDs
#                                         are saved in DIR/*.pid), nothing else
#
# Afterwards `export SLURM_CONF=DIR/slurm.conf` points sbatch, squeue and scontrol at it.
# There is no slurmdbd: follow jobs with squeue and `scontrol show job`, not sacct.
set -euo pipefail

usage() { echo "usage: $0 install | start DIR | stop DIR" >&2; exit 2; }

install_packages() {
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
        slurmctld slurmd slurm-client munge >/dev/null
}

write_conf() {
    local dir=$1 node
    node=$(hostname -s)
    cat >"$dir/slurm.conf" <<EOF
ClusterName=jampipe-test
SlurmctldHost=localhost
SlurmUser=root
AuthType=auth/munge
AuthInfo=cred_expire=10,socket=$dir/munge/munge.socket
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
SchedulerParameters=batch_sched_delay=0,sched_interval=2
MinJobAge=3600
ReturnToService=2
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
NodeName=$node CPUs=$(nproc) RealMemory=$(( $(awk '/^MemTotal:/ {print $2}' /proc/meminfo) / 1024 * 9 / 10 )) State=UNKNOWN
PartitionName=test Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
}

start() {
    local dir=$1
    for cmd in munged slurmctld slurmd sbatch squeue scontrol; do
        command -v "$cmd" >/dev/null || { echo "$cmd not found: run '$0 install' (as root)" >&2; exit 1; }
    done
    mkdir -p "$dir"/{state,spool,log,munge}
    dir=$(cd "$dir" && pwd)
    chown munge:munge "$dir/munge"
    write_conf "$dir"
    # munged as the munge user, on a socket of our own (no system munged needed).
    runuser -u munge -- munged --socket="$dir/munge/munge.socket" \
        --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" \
        --seed-file="$dir/munge/munged.seed"
    cp "$dir/munge/munged.pid" "$dir/munged.pid"
    export SLURM_CONF=$dir/slurm.conf
    slurmctld  # both daemons fork and write their PID files
    slurmd -N "$(hostname -s)"
    for _ in $(seq 100); do
        if sinfo -h -o %t 2>/dev/null | grep -qx idle; then
            echo "slurm cluster up: export SLURM_CONF=$dir/slurm.conf"
            return 0
        fi
        sleep 0.2
    done
    echo "the node did not become idle within 20 s; logs in $dir/log" >&2
    sinfo >&2 || true
    exit 1
}

stop() {
    local dir=$1 name pid
    for name in slurmd slurmctld munged; do
        [ -f "$dir/$name.pid" ] || continue
        pid=$(cat "$dir/$name.pid")
        # Only a process that is still the daemon we started (the PID may be reused).
        if [ -n "$pid" ] && grep -q "$name" "/proc/$pid/comm" 2>/dev/null; then
            kill "$pid"
            for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        fi
        rm -f "$dir/$name.pid"
    done
}

case "${1:-}" in
    install) install_packages ;;
    start) [ $# -eq 2 ] || usage; start "$2" ;;
    stop) [ $# -eq 2 ] || usage; stop "$2" ;;
    *) usage ;;
esac
