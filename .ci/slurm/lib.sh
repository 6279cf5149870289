# shellcheck shell=bash disable=SC2034  # sourced: the variables are used by the scripts
# Shared paths and helpers of .ci/slurm/{start,stop,smoke}; sourced, not run.
# Every file of the private cluster lives under one state folder so that
# several checkouts (or a system Slurm) never share sockets, ports or data.

# State folder; override with REEFMESH_SLURM_DIR.
SLURM_STATE_DIR="${REEFMESH_SLURM_DIR:-/tmp/reefmesh-slurm}"
# First of four consecutive TCP ports (slurmctld, slurmd, slurmdbd, mariadb),
# all bound to loopback; away from Slurm's defaults (6817-6819) and MariaDB's
# (3306) so a system instance cannot clash.
SLURM_PORT_BASE="${REEFMESH_SLURM_PORT_BASE:-16817}"
# Seconds start waits for each daemon (and for the node to be idle).
SLURM_TIMEOUT_S="${REEFMESH_SLURM_TIMEOUT:-60}"
# Seconds stop gives a daemon to exit after SIGTERM before SIGKILL.
SLURM_STOP_GRACE_S=15

SLURM_CLUSTER=reefmesh
# Marker proving a folder is ours before start wipes it.
SLURM_MARKER="$SLURM_STATE_DIR/.reefmesh-slurm"
SLURM_ETC="$SLURM_STATE_DIR/etc"
SLURM_RUN="$SLURM_STATE_DIR/run"
SLURM_LOG="$SLURM_STATE_DIR/log"
SLURM_CONF_FILE="$SLURM_ETC/slurm.conf"
SLURM_ENV_FILE="$SLURM_STATE_DIR/env.sh"
MUNGE_DIR="$SLURM_STATE_DIR/munge"
MUNGE_SOCKET="$MUNGE_DIR/munge.socket"
MYSQL_DIR="$SLURM_STATE_DIR/mysql"
MYSQL_SOCKET="$MYSQL_DIR/mysqld.sock"
# Empty datadir made once by mariadb-install-db; start copies it.
MYSQL_TEMPLATE="$SLURM_STATE_DIR/mysql-template"

SLURMCTLD_PORT=$((SLURM_PORT_BASE))
SLURMD_PORT=$((SLURM_PORT_BASE + 1))
SLURMDBD_PORT=$((SLURM_PORT_BASE + 2))
MYSQL_PORT=$((SLURM_PORT_BASE + 3))

# Daemons in start order; stop walks it backwards. Each entry is
# "name:pidfile:expected process name (/proc/PID/comm)".
SLURM_DAEMONS=(
  "munged:$SLURM_RUN/munged.pid:munged"
  "mariadbd:$SLURM_RUN/mariadbd.pid:mariadbd"
  "slurmdbd:$SLURM_RUN/slurmdbd.pid:slurmdbd"
  "slurmctld:$SLURM_RUN/slurmctld.pid:slurmctld"
  "slurmd:$SLURM_RUN/slurmd.pid:slurmd"
)

slurm_log() { echo "[slurm] $*" >&2; }

# Serialises start and stop of one state folder (e.g. two tests starting the
# cluster at once): holds an exclusive lock on <state>.lock on fd 9 until the
# script exits. A stop run by start inherits the lock (and skips this).
# Daemons must not inherit fd 9 (launch closes it), or they would hold the
# lock for ever.
slurm_lock() {
  [ "${REEFMESH_SLURM_LOCK_HELD:-}" = "$SLURM_STATE_DIR" ] && return 0
  exec 9>"$SLURM_STATE_DIR.lock"
  if ! flock -w "$((3 * SLURM_TIMEOUT_S))" 9; then
    slurm_log "ERROR: another start/stop holds $SLURM_STATE_DIR.lock"
    exit 1
  fi
  export REEFMESH_SLURM_LOCK_HELD="$SLURM_STATE_DIR"
}

# Prints the pid recorded in $1 if that process is alive (not a zombie) and
# named $2. Checking the name guards against a recycled pid.
slurm_live_pid() {
  local pidfile=$1 comm=$2 pid
  [ -s "$pidfile" ] || return 1
  pid=$(tr -dc '0-9' <"$pidfile")
  [ -n "$pid" ] && [ -e "/proc/$pid" ] || return 1
  [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$comm" ] || return 1
  [ "$(awk '{print $3}' "/proc/$pid/stat" 2>/dev/null)" != Z ] || return 1
  echo "$pid"
}

# Prints the tail of every daemon log and output to stderr, on failure.
slurm_dump_logs() {
  local f
  for f in "$SLURM_LOG"/*.log "$SLURM_LOG"/*.out; do
    [ -s "$f" ] || continue
    echo "===== $f (last 40 lines) =====" >&2
    tail -n 40 "$f" >&2
  done
}
