#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for tests that submit jobs with sbatch.
#
# Usage (as root; Debian's packages slurmctld, slurmd, slurm-client and munge, no systemd):
#   scripts/local-slurm.sh install        install the packages if sbatch or slurmctld is missing
#   scripts/local-slurm.sh start [DIR]    start munged, slurmctld and slurmd (reusing them if
#                                         already up) and print `export SLURM_CONF=DIR/slurm.conf`
#   scripts/local-slurm.sh stop [DIR]     stop the daemons started with DIR
#   scripts/local-slurm.sh status [DIR]   exit 0 if the cluster is up, 1 if not
#
# DIR holds the configuration, state, pid and log files; it defaults to
# ${TMPDIR:-/tmp}/windload-slurm. A test harness typically runs
#   eval "$(scripts/local-slurm.sh start)"   # then sbatch, squeue, sinfo use the cluster
#   ...
#   scripts/local-slurm.sh stop
# The node is called `localhost`, has every CPU (nproc) and a partition `debug` (the default).
# There is no accounting: follow jobs with `squeue -h -j ID` until it prints nothing. Submit
# dependent jobs with `--kill-on-invalid-dep=yes`, or one failed array task leaves them pending
# (DependencyNeverSatisfied) for ever.
set -euo pipefail

export PATH="${PATH:-/usr/bin:/bin}:/usr/sbin:/sbin"
export DEBIAN_FRONTEND=noninteractive
START_TIMEOUT_S=60

die() { echo "local-slurm: $*" >&2; exit 1; }

# True if the pid in file $1 is a live process.
alive() { [[ -s $1 ]] && kill -0 "$(cat "$1")" 2>/dev/null; }

install_packages() {
    command -v sbatch >/dev/null && command -v slurmctld >/dev/null && command -v slurmd >/dev/null &&
        command -v munged >/dev/null && return 0
    [[ $(id -u) -eq 0 ]] || die "installing the Slurm packages needs root"
    local log
    log=$(mktemp)
    if ! { apt-get update && apt-get install -y slurmctld slurmd slurm-client munge; } >"$log" 2>&1; then
        tail -n 30 "$log" >&2
        rm -f "$log"
        die "apt-get failed (output above)"
    fi
    rm -f "$log"
}

write_conf() {
    local mem_mib
    mem_mib=$(awk '/^MemAvailable:/ { print int($2 / 1024 * 0.9) }' /proc/meminfo)
    cat >"$CONF" <<EOF
ClusterName=windload
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/slurmctld.log
SlurmdLogFile=$DIR/slurmd.log
JobCompType=jobcomp/none
MpiDefault=none
NodeName=localhost CPUs=$(nproc) RealMemory=$mem_mib State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
}

# munged is shared by the whole machine: start it only if it is not answering, and then
# remember its pid in DIR so that stop ends only a munged started here.
start_munge() {
    munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && return 0
    [[ -s /etc/munge/munge.key ]] || die "no /etc/munge/munge.key (is the munge package installed?)"
    mkdir -p /run/munge
    chown munge:munge /run/munge
    rm -f /run/munge/munged.pid
    su -s /bin/sh munge -c /usr/sbin/munged || die "munged did not start (see /var/log/munge/munged.log)"
    cp /run/munge/munged.pid "$DIR/munged.pid"
    munge -n | unmunge >/dev/null || die "munged started but munge -n | unmunge fails"
}

# A failed start: the message and the logs' tails on stderr, the Slurm daemons stopped, exit 1.
fail() {
    {
        echo "local-slurm: $*"
        local log
        for log in "$DIR/slurmctld.log" "$DIR/slurmd.log"; do
            echo "--- $log"
            tail -n 20 "$log" 2>/dev/null || true
        done
    } >&2
    stop_daemons
    exit 1
}

node_state() { sinfo -h -n localhost -o %t 2>/dev/null || true; }

# Up: both daemons alive and the node usable (idle, or running jobs).
is_up() { alive "$DIR/slurmctld.pid" && alive "$DIR/slurmd.pid" && [[ $(node_state) =~ ^(idle|mix|alloc)$ ]]; }

start() {
    install_packages
    mkdir -p "$DIR/state" "$DIR/spool"
    if ! is_up; then
        stop_daemons
        local others
        others=$(pgrep -d ' ' -r R,S,D -x 'slurm(ctl)?d') &&
            die "Slurm daemons not started from $DIR are running (pids $others); stop them first"
        write_conf
        : >"$DIR/slurmctld.log"
        : >"$DIR/slurmd.log"
        start_munge
        slurmctld -c -f "$CONF" || fail "slurmctld did not start"
        slurmd -f "$CONF" -N localhost || fail "slurmd did not start"
        local deadline=$((SECONDS + START_TIMEOUT_S))
        until alive "$DIR/slurmctld.pid" && alive "$DIR/slurmd.pid" && [[ $(node_state) == idle ]]; do
            ((SECONDS < deadline)) || fail "node not idle after ${START_TIMEOUT_S} s (state: '$(node_state)')"
            sleep 0.5
        done
    fi
    echo "export SLURM_CONF=$CONF"
}

# Sends SIGTERM to the pid in each file, then waits (up to 30 s) until they have all exited.
kill_and_wait() {
    local file pids=()
    for file in "$@"; do
        if alive "$file"; then
            pids+=("$(cat "$file")")
            kill "${pids[-1]}" 2>/dev/null || true
        fi
    done
    local deadline=$((SECONDS + 30)) pid
    for pid in "${pids[@]}"; do
        while kill -0 "$pid" 2>/dev/null; do
            ((SECONDS < deadline)) || die "process $pid did not exit"
            sleep 0.2
        done
    done
    rm -f "$@"
}

stop_daemons() { kill_and_wait "$DIR/slurmd.pid" "$DIR/slurmctld.pid"; }

stop() {
    stop_daemons
    kill_and_wait "$DIR/munged.pid"
}

cmd=${1:-}
DIR=$(realpath -m "${2:-${TMPDIR:-/tmp}/windload-slurm}")
CONF=$DIR/slurm.conf
export SLURM_CONF=$CONF
case $cmd in
    install) install_packages ;;
    start) start ;;
    stop) stop ;;
    status) if is_up; then echo "up ($CONF)"; else echo "down"; exit 1; fi ;;
    *) die "usage: $0 install | start [DIR] | stop [DIR] | status [DIR]" ;;
esac
