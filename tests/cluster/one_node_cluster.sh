#!/usr/bin/env bash
# Starts or stops a real Slurm cluster of one node on this machine, for the cluster test
# (docs/cluster.md): munged, slurmctld and slurmd, as root, without systemd (Debian 12's
# slurm-wlm and munge, which scripts/install-deps.sh installs).
#
#   one_node_cluster.sh start STATE_DIR   writes /etc/slurm/slurm.conf, starts the daemons and
#                                          returns once the node takes jobs
#   one_node_cluster.sh stop STATE_DIR    stops the daemons it started (a munged that already ran
#                                          is left running), puts back a slurm.conf of the machine's
#                                          own that start set aside, and returns only once each
#                                          has exited (slurmctld writes its state into STATE_DIR
#                                          as it stops: removing the folder earlier races with it)
set -euo pipefail
action=${1:?usage: one_node_cluster.sh start|stop STATE_DIR}
mkdir -p "${2:?usage: one_node_cluster.sh start|stop STATE_DIR}"
state_dir=$(cd "$2" && pwd)
munge_pid=/run/munge/munged.pid
saved_conf=$state_dir/slurm.conf.of-this-machine

# Whether munge's pid file names a running munged (a file left by an earlier boot may name a process
# that is no longer munged: it is never signalled).
munged_runs() { [[ -s $munge_pid && $(cat "/proc/$(<"$munge_pid")/comm" 2>/dev/null) == munged ]]; }

# Sends SIGTERM to the process of each pid file and waits (at most 60 s each) until it is gone.
stop_daemons() {
  local file pid
  for file in "$@"; do
    [[ -s $file ]] || continue
    pid=$(<"$file")
    kill "$pid" 2>/dev/null || continue
    for _ in $(seq 600); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.1
    done
    if kill -0 "$pid" 2>/dev/null; then
      echo "one_node_cluster: process $pid ($file) still runs 60 s after SIGTERM; killing it" >&2
      kill -9 "$pid" 2>/dev/null || true
    fi
  done
}

# Waits up to $1 seconds of wall clock for the command after $3 to succeed (a try of scontrol or
# sinfo ends within Slurm's message timeout, 10 s); gives up at once, with the end of its log, when
# the daemon of pid file $2 (log $3) has exited.
wait_until() {
  local seconds=$1 pid_file=$2 log=$3; shift 3
  local deadline=$((SECONDS + seconds))
  while ((SECONDS < deadline)); do
    "$@" >/dev/null 2>&1 && return 0
    if [[ -s $pid_file ]] && ! kill -0 "$(<"$pid_file")" 2>/dev/null; then
      echo "one_node_cluster: $(basename "$pid_file" .pid) exited while waiting for: $*; the end of $log:" >&2
      tail -n 5 "$log" >&2
      return 1
    fi
    sleep 1
  done
  echo "one_node_cluster: gave up after $seconds s waiting for: $*" >&2
  return 1
}

case $action in
  stop)
    # slurmd first (it reports to slurmctld), the controller next, munge last.
    stop_daemons "$state_dir/slurmd.pid" "$state_dir/slurmctld.pid"
    if [[ -e $state_dir/started-munged ]] && munged_runs; then stop_daemons "$munge_pid"; fi
    if [[ -e $saved_conf ]]; then mv -f "$saved_conf" /etc/slurm/slurm.conf; fi
    ;;
  start)
    node=$(hostname -s)
    mkdir -p "$state_dir/spool" "$state_dir/saved" /etc/slurm /run/munge /var/log/munge /var/lib/munge
    # A configuration of the machine's own is set aside, and put back by stop.
    if [[ -s /etc/slurm/slurm.conf ]] && ! grep -q '^ClusterName=triax-test$' /etc/slurm/slurm.conf; then
      mv /etc/slurm/slurm.conf "$saved_conf"
    fi
    cat >/etc/slurm/slurm.conf <<CONF
ClusterName=triax-test
SlurmctldHost=$node
SlurmUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
StateSaveLocation=$state_dir/saved
SlurmdSpoolDir=$state_dir/spool
SlurmctldPidFile=$state_dir/slurmctld.pid
SlurmdPidFile=$state_dir/slurmd.pid
SlurmctldLogFile=$state_dir/slurmctld.log
SlurmdLogFile=$state_dir/slurmd.log
NodeName=$node CPUs=$(nproc) State=UNKNOWN
PartitionName=main Nodes=$node Default=YES MaxTime=INFINITE State=UP
CONF
    if [[ ! -s /etc/munge/munge.key ]]; then
      mkdir -p /etc/munge
      head -c 1024 /dev/urandom >/etc/munge/munge.key
    fi
    chown -R munge:munge /etc/munge /run/munge /var/log/munge /var/lib/munge
    chmod 0400 /etc/munge/munge.key
    if ! munged_runs; then
      rm -f "$munge_pid" /run/munge/munge.socket.2 /run/munge/munge.socket.2.lock
      su -s /bin/sh munge -c /usr/sbin/munged
      touch "$state_dir/started-munged"
    fi
    slurmctld
    wait_until 60 "$state_dir/slurmctld.pid" "$state_dir/slurmctld.log" scontrol ping
    slurmd
    node_idle() { sinfo -h -n "$node" -o %t | grep -q idle; }
    wait_until 60 "$state_dir/slurmd.pid" "$state_dir/slurmd.log" node_idle
    ;;
  *)
    echo "usage: one_node_cluster.sh start|stop STATE_DIR" >&2
    exit 2
    ;;
esac
