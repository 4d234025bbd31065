#!/usr/bin/env bash
# A single-host Slurm cluster for trying cloudbake's tiled bakes (docs/SCALING.md).
#
#   scripts/slurm-local.sh start    # munge key, slurm.conf for this host, munged, slurmctld, slurmd; waits until the node is idle
#   scripts/slurm-local.sh status   # the controller, the node, the queue
#   scripts/slurm-local.sh env      # prints: export SLURM_CONF=...   (eval "$(scripts/slurm-local.sh env)")
#   scripts/slurm-local.sh stop     # stops all three daemons (by their pid files) and removes the state folder
#
# Everything lives in one folder, $CLOUDBAKE_SLURM_DIR (default /run/cloudbake-slurm): its own
# munge key and socket, slurm.conf, state, spool and logs, so the machine's /etc/slurm and
# /etc/munge are left alone. Clients find the cluster through SLURM_CONF. Needs root (the
# daemons run as root: SlurmUser=root) and Debian's slurm-wlm and munge
# (scripts/install-deps.sh). Ports: $CLOUDBAKE_SLURM_PORT (controller, default 6817) and
# the next one (slurmd). Set CLOUDBAKE_SLURM_KEEP=1 to keep the folder (logs) on stop.
set -euo pipefail

DIR=${CLOUDBAKE_SLURM_DIR:-/run/cloudbake-slurm}
PORT=${CLOUDBAKE_SLURM_PORT:-6817}
CONF=$DIR/slurm.conf
HOST=$(hostname -s)
START_TIMEOUT=${CLOUDBAKE_SLURM_TIMEOUT:-60}   # seconds for each daemon to come up

say() { echo "slurm-local: $*" >&2; }
die() { say "$*"; exit 1; }

need_tools() {
  local t
  for t in munged slurmctld slurmd sbatch sinfo scontrol squeue; do
    command -v "$t" >/dev/null || die "$t not found: install Debian's slurm-wlm and munge (scripts/install-deps.sh)"
  done
  [ "$(id -u)" = 0 ] || die "run as root: the local cluster's daemons run as root (SlurmUser=root)"
}

pid_alive() { [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

# The node line from slurmd itself (CPUs, sockets, cores, threads, RealMemory), so the node
# never registers with less than it claims (which would drain it).
node_line() {
  local line
  line=$(slurmd -C 2>/dev/null | grep '^NodeName=' | head -1) || true
  [ -n "$line" ] || line="NodeName=$HOST CPUs=$(nproc)"
  # Slurm's own name for the node must be this host's short name.
  echo "$line" | sed -e "s/^NodeName=[^ ]*/NodeName=$HOST NodeAddr=127.0.0.1 NodeHostname=$HOST/" -e 's/ UpTime=.*//'
}

write_conf() {
  mkdir -p "$DIR/munge" "$DIR/state" "$DIR/spool"
  chmod 0700 "$DIR" "$DIR/munge"
  cat > "$CONF" <<EOF
# Written by scripts/slurm-local.sh: a one-node cluster on $HOST.
ClusterName=cloudbake
# Addresses given, so that nothing depends on the host name resolving (fresh containers).
SlurmctldHost=$HOST(127.0.0.1)
SlurmUser=root
SlurmdUser=root
SlurmctldPort=$PORT
SlurmdPort=$((PORT + 1))
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$DIR/munge/munge.socket.2
# No cgroups in containers and minimal VMs: plain process tracking, no task binding.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
MaxArraySize=100001
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/slurmctld.log
SlurmdLogFile=$DIR/slurmd.log
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
SlurmctldTimeout=30
SlurmdTimeout=60
InactiveLimit=0
MinJobAge=300
KillWait=10
$(node_line) State=UNKNOWN
PartitionName=local Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
}

start_munge() {
  if pid_alive "$DIR/munge/munged.pid"; then return; fi
  if [ ! -s "$DIR/munge/munge.key" ]; then
    dd if=/dev/urandom of="$DIR/munge/munge.key" bs=1024 count=1 status=none
    chmod 0400 "$DIR/munge/munge.key"
  fi
  munged --force --key-file="$DIR/munge/munge.key" --socket="$DIR/munge/munge.socket.2" \
         --pid-file="$DIR/munge/munged.pid" --log-file="$DIR/munge/munged.log" --seed-file="$DIR/munge/munged.seed" \
    || die "munged would not start: $(tail -3 "$DIR/munge/munged.log" 2>/dev/null)"
  local i
  for ((i = 0; i < START_TIMEOUT * 10; ++i)); do
    [ -S "$DIR/munge/munge.socket.2" ] && return
    sleep 0.1
  done
  die "munged did not open its socket in ${START_TIMEOUT}s: $(tail -3 "$DIR/munge/munged.log" 2>/dev/null)"
}

wait_for() {  # wait_for SECONDS WHAT COMMAND...: until COMMAND succeeds
  local seconds=$1 what=$2 i
  shift 2
  for ((i = 0; i < seconds * 4; ++i)); do
    "$@" >/dev/null 2>&1 && return 0
    sleep 0.25
  done
  return 1
}

# slurmd 22.05 initializes its cgroup plugin even with proctrack/linuxproc and task/none, and
# fails where no cgroup filesystem is mounted at all (a chroot or a minimal container whose
# /sys is a bare sysfs). There, mount a minimal cgroup v1 layout (a tmpfs with the named,
# controller-less "systemd" hierarchy) and take it down again on stop; machines that have
# cgroups mounted are left alone.
CGROUP=/sys/fs/cgroup
cgroup_mounted() { case "$(stat -f -c %T "$CGROUP" 2>/dev/null)" in cgroup2fs|tmpfs|cgroupfs) return 0 ;; *) return 1 ;; esac; }
ensure_cgroup() {
  cgroup_mounted && return 0
  [ -d "$CGROUP" ] || mkdir -p "$CGROUP" 2>/dev/null || return 0
  mount -t tmpfs -o mode=755 cgroup "$CGROUP" || { say "no cgroup filesystem and cannot mount one on $CGROUP; slurmd may not start"; return 0; }
  mkdir -p "$CGROUP/systemd"
  mount -t cgroup -o none,name=systemd cgroup "$CGROUP/systemd" || say "cannot mount the named systemd cgroup hierarchy"
  touch "$DIR/mounted-cgroup"
  say "mounted a minimal cgroup v1 layout on $CGROUP (none was mounted)"
}
release_cgroup() {
  [ -f "$DIR/mounted-cgroup" ] || return 0
  umount "$CGROUP/systemd" 2>/dev/null || true
  umount "$CGROUP" 2>/dev/null || true
}

node_state() { SLURM_CONF=$CONF sinfo -h -n "$HOST" -o %T 2>/dev/null | head -1; }
node_idle() { case "$(node_state)" in idle|mixed|allocated) return 0 ;; *) return 1 ;; esac; }

start() {
  need_tools
  if pid_alive "$DIR/slurmctld.pid" && pid_alive "$DIR/slurmd.pid"; then
    say "already running (SLURM_CONF=$CONF)"
    echo "export SLURM_CONF=$CONF"
    return
  fi
  write_conf
  start_munge
  export SLURM_CONF=$CONF
  if ! pid_alive "$DIR/slurmctld.pid"; then
    slurmctld -f "$CONF" || die "slurmctld would not start: $(tail -5 "$DIR/slurmctld.log" 2>/dev/null)"
  fi
  wait_for "$START_TIMEOUT" controller sh -c "scontrol ping | grep -q UP" \
    || die "slurmctld did not answer in ${START_TIMEOUT}s (port $PORT taken? set CLOUDBAKE_SLURM_PORT): $(tail -5 "$DIR/slurmctld.log" 2>/dev/null)"
  ensure_cgroup
  if ! pid_alive "$DIR/slurmd.pid"; then
    slurmd -f "$CONF" || die "slurmd would not start: $(tail -5 "$DIR/slurmd.log" 2>/dev/null)"
  fi
  # The node registers as idle; one that comes back drained or down is resumed once.
  if ! wait_for "$START_TIMEOUT" node node_idle; then
    scontrol update nodename="$HOST" state=resume >/dev/null 2>&1 || true
    wait_for 20 node node_idle \
      || die "node $HOST is '$(node_state)', not idle, after ${START_TIMEOUT}s: $(tail -5 "$DIR/slurmd.log" 2>/dev/null)"
  fi
  say "cluster up: node $HOST $(node_state), controller on port $PORT, state in $DIR"
  echo "export SLURM_CONF=$CONF"
}

stop_pid() {  # stop_pid PIDFILE NAME: SIGTERM, wait, SIGKILL
  local f=$1 name=$2 i pid
  pid_alive "$f" || return 0
  pid=$(cat "$f")
  kill "$pid" 2>/dev/null || true
  for ((i = 0; i < 80; ++i)); do
    kill -0 "$pid" 2>/dev/null || return 0
    sleep 0.25
  done
  say "$name ($pid) did not stop in 20 s: killing it"
  kill -9 "$pid" 2>/dev/null || true
}

stop() {
  [ -d "$DIR" ] || { say "not running (no $DIR)"; return; }
  # Jobs first, so no task outlives the cluster; then the daemons.
  if pid_alive "$DIR/slurmctld.pid"; then
    SLURM_CONF=$CONF scancel --quiet --full -u root >/dev/null 2>&1 || true
  fi
  stop_pid "$DIR/slurmd.pid" slurmd
  stop_pid "$DIR/slurmctld.pid" slurmctld
  stop_pid "$DIR/munge/munged.pid" munged
  release_cgroup
  if [ "${CLOUDBAKE_SLURM_KEEP:-0}" = 1 ]; then
    say "stopped; logs kept in $DIR"
  else
    rm -rf "$DIR"
    say "stopped"
  fi
}

status() {
  [ -f "$CONF" ] || { say "not running (no $CONF)"; return 1; }
  export SLURM_CONF=$CONF
  local up=0
  pid_alive "$DIR/munge/munged.pid" && echo "munged: running ($(cat "$DIR/munge/munged.pid"))" || { echo "munged: stopped"; up=1; }
  pid_alive "$DIR/slurmctld.pid" && echo "slurmctld: running ($(cat "$DIR/slurmctld.pid"))" || { echo "slurmctld: stopped"; up=1; }
  pid_alive "$DIR/slurmd.pid" && echo "slurmd: running ($(cat "$DIR/slurmd.pid"))" || { echo "slurmd: stopped"; up=1; }
  [ $up = 0 ] || return 1
  sinfo
  squeue
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) status ;;
  env) echo "export SLURM_CONF=$CONF" ;;
  *) echo "usage: $0 start|stop|status|env" >&2; exit 2 ;;
esac
