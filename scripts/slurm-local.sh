#!/usr/bin/env bash
# A one-node SLURM cluster from Debian's slurm-wlm and munge packages, without
# systemd: munged, slurmctld and slurmd started in the background with the
# configuration in scripts/slurm/ and all state under one directory.
#
#   scripts/slurm-local.sh start [STATE_DIR]   # prints the SLURM_CONF to export
#   scripts/slurm-local.sh stop  [STATE_DIR]
#   scripts/slurm-local.sh status [STATE_DIR]
#
# STATE_DIR defaults to $SHAKELAB_SLURM_DIR or /tmp/shakelab-slurm. Runs as root, or
# as a user with sudo (the daemons run as root; jobs run as the submitting user).
# `start` exits non-zero with a message when the cluster cannot be started (no
# packages, no root/sudo, daemons failing): tests use that to skip.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
cmd="${1:-status}"
state="${2:-${SHAKELAB_SLURM_DIR:-/tmp/shakelab-slurm}}"
conf="$state/slurm.conf"

as_root() {
  if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo -n "$@"; fi
}
die() { echo "slurm-local: $*" >&2; exit 1; }

pid_alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

stop() {
  for d in slurmd slurmctld munged; do
    local pf="$state/$d.pid"
    [ "$d" = munged ] && pf="$state/munge/munged.pid"
    if [ -f "$pf" ]; then
      as_root kill "$(cat "$pf")" 2>/dev/null || true
      for _ in $(seq 50); do pid_alive "$pf" || break; sleep 0.1; done
      as_root rm -f "$pf"
    fi
  done
  echo "slurm-local: stopped ($state)"
}

start() {
  for p in munged slurmctld slurmd sbatch squeue scontrol; do
    command -v "$p" >/dev/null 2>&1 || [ -x "/usr/sbin/$p" ] || die "'$p' not found: install slurm-wlm and munge (scripts/install-deps.sh)"
  done
  if [ "$(id -u)" -ne 0 ] && ! sudo -n true 2>/dev/null; then die "needs root or passwordless sudo to start slurmd"; fi
  if pid_alive "$state/slurmctld.pid" && pid_alive "$state/slurmd.pid"; then
    echo "slurm-local: already running; export SLURM_CONF=$conf"; return 0
  fi
  stop >/dev/null 2>&1 || true
  as_root mkdir -p "$state/munge" "$state/ctld" "$state/d"
  as_root chmod 0755 "$state"
  as_root chmod 0700 "$state/munge"
  # Our own munge key (the system one may be missing or owned by another user).
  if ! as_root test -f "$state/munge/munge.key"; then
    as_root dd if=/dev/urandom of="$state/munge/munge.key" bs=1024 count=1 status=none
    as_root chmod 0400 "$state/munge/munge.key"
  fi
  local munged; munged="$(command -v munged || echo /usr/sbin/munged)"
  as_root "$munged" --force --key-file="$state/munge/munge.key" --socket="$state/munge/munge.socket" \
    --pid-file="$state/munge/munged.pid" --log-file="$state/munge/munged.log" --seed-file="$state/munge/munged.seed" \
    || die "munged did not start (see $state/munge/munged.log)"
  as_root chmod 0755 "$state/munge"  # clients (sbatch as the user) need the socket
  local host cpus mem user ctld_port d_port
  host="$(hostname -s)"
  cpus="$(nproc)"
  mem="$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)"
  user=root
  ctld_port="${SHAKELAB_SLURMCTLD_PORT:-16817}"
  d_port="${SHAKELAB_SLURMD_PORT:-16818}"
  sed -e "s|@HOST@|$host|g" -e "s|@USER@|$user|g" -e "s|@STATE@|$state|g" -e "s|@CPUS@|$cpus|g" \
      -e "s|@MEM_MB@|$mem|g" -e "s|@CTLD_PORT@|$ctld_port|g" -e "s|@D_PORT@|$d_port|g" \
      "$here/slurm/slurm.conf.in" | as_root tee "$conf" >/dev/null
  local ctld d; ctld="$(command -v slurmctld || echo /usr/sbin/slurmctld)"; d="$(command -v slurmd || echo /usr/sbin/slurmd)"
  as_root env SLURM_CONF="$conf" "$ctld" -f "$conf" -i || die "slurmctld did not start (see $state/slurmctld.log)"
  as_root env SLURM_CONF="$conf" "$d" -f "$conf" || die "slurmd did not start (see $state/slurmd.log)"
  for _ in $(seq 100); do
    if SLURM_CONF="$conf" sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
      echo "slurm-local: running on $host ($cpus CPUs); export SLURM_CONF=$conf"; return 0
    fi
    sleep 0.2
  done
  SLURM_CONF="$conf" sinfo 2>&1 | tail -3 >&2 || true
  tail -5 "$state/slurmctld.log" "$state/slurmd.log" >&2 2>/dev/null || true
  die "the node did not become idle within 20 s"
}

case "$cmd" in
  start) start ;;
  stop) stop ;;
  status) if pid_alive "$state/slurmctld.pid" && pid_alive "$state/slurmd.pid"; then
            echo "slurm-local: running; export SLURM_CONF=$conf"; SLURM_CONF="$conf" sinfo
          else echo "slurm-local: not running"; exit 1; fi ;;
  *) die "usage: $0 start|stop|status [STATE_DIR]" ;;
esac
