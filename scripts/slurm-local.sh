#!/usr/bin/env bash
# A one-node Slurm cluster on this machine (localhost), for `granlab campaign --engine slurm`
# on a laptop and in CI:
#
#   scripts/slurm-local.sh start     # munge, slurmctld and slurmd; waits until the node is idle
#   scripts/slurm-local.sh status    # sinfo and squeue
#   scripts/slurm-local.sh stop      # stops slurmd, slurmctld (and munged, if it started it)
#
# Needs Slurm and munge from the system's packages (Debian/Ubuntu:
# `apt-get install slurmctld slurmd munge slurm-client`) and root (sudo): the daemons run as
# root and the configuration goes to /etc/slurm/slurm.conf, where Slurm's commands look for
# it. An existing slurm.conf that this script did not write is never replaced. The node has
# this machine's cores and memory, one partition `local` (the default); the state, logs and
# pid files are under GRANLAB_SLURM_STATE (default /var/tmp/granlab-slurm). No accounting
# database: `sacct` has nothing to say here, `squeue` is what `granlab campaign` follows.
set -euo pipefail

state=${GRANLAB_SLURM_STATE:-/var/tmp/granlab-slurm}
conf=${SLURM_CONF:-/etc/slurm/slurm.conf}
marker="# Written by granlab scripts/slurm-local.sh"

die() { echo "slurm-local: $*" >&2; exit 1; }

need() {
    for p in "$@"; do
        command -v "$p" > /dev/null || die "$p not found: install slurmctld, slurmd, munge and slurm-client"
    done
}

write_conf() {
    if [ -f "$conf" ] && ! grep -qF "$marker" "$conf"; then
        die "$conf exists and was not written by this script: not replacing it"
    fi
    local host cpus mem
    host=$(hostname -s)
    cpus=$(nproc)
    # Slurm wants MiB; leave a little to the system.
    mem=$(awk '/MemTotal/ { printf "%d", $2 / 1024 * 0.9 }' /proc/meminfo)
    mkdir -p "$(dirname "$conf")" "$state/ctld" "$state/d"
    cat > "$conf" <<EOF
$marker: a one-node cluster on localhost.
ClusterName=granlab-local
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/d
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$state/slurmctld.log
SlurmdLogFile=$state/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
MinJobAge=600
KillWait=5
SchedulerParameters=sched_interval=1
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
}

running() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2> /dev/null; }

start_munge() {
    if munge -n > /dev/null 2>&1 </dev/null; then return; fi
    [ -f /etc/munge/munge.key ] || die "no /etc/munge/munge.key (the munge package makes one; or run mungekey)"
    mkdir -p /run/munge /var/log/munge /var/lib/munge
    chown munge:munge /run/munge /var/log/munge /var/lib/munge 2> /dev/null || true
    if id munge > /dev/null 2>&1; then
        runuser -u munge -- /usr/sbin/munged
    else
        /usr/sbin/munged --force
    fi
    touch "$state/munged-started-here"
    for _ in $(seq 50); do
        munge -n > /dev/null 2>&1 </dev/null && return
        sleep 0.1
    done
    die "munged did not start"
}

start() {
    need slurmctld slurmd munged sinfo scontrol
    [ "$(id -u)" = 0 ] || die "run it as root (sudo): the daemons and /etc/slurm need it"
    mkdir -p "$state"
    write_conf
    start_munge
    running "$state/slurmctld.pid" || slurmctld
    running "$state/slurmd.pid" || slurmd
    local host
    host=$(hostname -s)
    for _ in $(seq 120); do
        local s
        s=$(sinfo -h -n "$host" -o %T 2> /dev/null || true)
        case "$s" in
            idle*|mixed*|allocated*) echo "slurm-local: node $host is $s (partition local, $(nproc) CPUs)"; return ;;
            down*|drain*) scontrol update nodename="$host" state=resume 2> /dev/null || true ;;
        esac
        sleep 0.5
    done
    echo "slurm-local: the node did not come up; the logs:" >&2
    tail -n 20 "$state/slurmctld.log" "$state/slurmd.log" >&2 || true
    exit 1
}

stop() {
    for d in slurmd slurmctld; do
        if running "$state/$d.pid"; then
            kill "$(cat "$state/$d.pid")"
            for _ in $(seq 50); do running "$state/$d.pid" || break; sleep 0.1; done
        fi
    done
    if [ -f "$state/munged-started-here" ]; then
        local pid
        pid=$(cat /run/munge/munged.pid 2> /dev/null || true)
        [ -n "$pid" ] && kill "$pid" 2> /dev/null || true
        rm -f "$state/munged-started-here"
    fi
    echo "slurm-local: stopped"
}

status() {
    need sinfo squeue
    sinfo
    squeue
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    status) status ;;
    *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
