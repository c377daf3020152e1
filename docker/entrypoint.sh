#!/usr/bin/env bash
# Entrypoint of the swarm image: set up the real link impairment, then run the role's command
# unprivileged.
#
# Link impairment of this container's own egress (all optional; the netem syntax):
#   NETEM_DELAY=20ms  NETEM_JITTER=5ms  NETEM_LOSS=1%   (NETEM_DEV, default eth0)
#   NETEM_MODE=auto | tc | nfqueue | off   (default auto)
#     tc       `tc qdisc replace dev $NETEM_DEV root netem delay .. jitter .. loss ..`; fails if the
#              kernel has no sch_netem.
#     nfqueue  the same impairment applied by a small user-space delayer (netem_nfqueue.py) to the
#              packets an iptables NFQUEUE rule hands it, for kernels built without sch_netem.
#     auto     tc, and nfqueue when the kernel does not know the netem qdisc.
#   Any of them needs `cap_add: [NET_ADMIN]`; a requested impairment that cannot be applied stops
#   the container with the reason (set NETEM_MODE=off to run without it).
#
# Routing: SWARM_ROUTER=tcp/10.0.0.5:7447 prepends `connect/endpoints=["tcp/10.0.0.5:7447"]` to
# ZENOH_CONFIG_OVERRIDE (which agents/session.py applies last, so it beats --connect).
#
# Start-up barrier: SWARM_WAIT_FOR=<key> waits (SWARM_WAIT_TIMEOUT s, default 60) until some
# subscriber to that key is reachable through SWARM_WAIT_CONNECT (default tcp/router:7447, tls/...
# with SWARM_CREDENTIALS, or SWARM_ROUTER) before the command starts; compose uses it to start the agents once the recorder
# listens.
#
# SWARM_TERM_GRACE=<s>: on SIGTERM/SIGINT the command gets that many seconds to end by itself
# before the signal is passed on. Compose's --abort-on-container-exit stops every container as soon
# as the first agent ends at the run's stop; the other agents, already finishing, then still exit
# 0, and the orchestrator still writes its outputs. (stop_grace_period, then SIGKILL, still apply.)
#
# User: when started as root, the command runs as the owner of /data if that is not root, else as
# SWARM_DATA_OWNER=<uid>:<gid> (the compose file names the user who wrote it, so that the outputs
# are that user's: root stays root), else as `swarm` (uid 1000; /data is then handed to it); always
# with no capabilities. SWARM_RUN_AS=root keeps root with its capabilities.
#
# Credentials: SWARM_CREDENTIALS=<dir> names this container's role's credentials (compose mounts
# them read-only at /credentials, files 0600 owned by whoever generated them); SWARM_CREDENTIALS=<file>
# names them as one tar archive (a Docker secret is one file: `stack` mounts each role's at
# /run/secrets/<role>, readable by root only), unpacked first into a private folder. Before dropping root
# they are copied to /run/swarm-credentials (0700, files 0600, owned by the user the command runs
# as) and SWARM_CREDENTIALS points there.
set -euo pipefail

log() { printf 'swarm-entrypoint: %s\n' "$*" >&2; }
die() { log "error: $*"; exit 78; }

netem_args() {
  local args=()
  if [ -n "${NETEM_DELAY:-}" ] || [ -n "${NETEM_JITTER:-}" ]; then
    args+=(delay "${NETEM_DELAY:-0ms}")
    [ -z "${NETEM_JITTER:-}" ] || args+=("$NETEM_JITTER")
  fi
  [ -z "${NETEM_LOSS:-}" ] || args+=(loss "$NETEM_LOSS")
  [ "${#args[@]}" -eq 0 ] || printf '%s\n' "${args[@]}"
}

apply_tc() {
  local dev=$1; shift
  local err
  if err=$(tc qdisc replace dev "$dev" root netem "$@" 2>&1); then
    log "tc netem on $dev: $*"
    return 0
  fi
  log "tc qdisc replace dev $dev root netem $*: $err"
  case "$err" in
    *"qdisc kind is unknown"*) return 2 ;;  # kernel without CONFIG_NET_SCH_NETEM
    *) return 1 ;;
  esac
}

apply_nfqueue() {
  local dev=$1
  local helper=/usr/local/lib/swarm/netem_nfqueue.py
  local queue=${NETEM_QUEUE:-7}
  local ipt
  ipt=$(command -v iptables-legacy || command -v iptables) || die "NETEM_MODE=nfqueue needs iptables"
  local ready=/run/netem-nfqueue.ready
  rm -f "$ready"
  python3 "$helper" --queue "$queue" --delay "${NETEM_DELAY:-0ms}" --jitter "${NETEM_JITTER:-0ms}" \
    --loss "${NETEM_LOSS:-0%}" --ready-file "$ready" &
  local pid=$!
  for _ in $(seq 100); do
    [ -e "$ready" ] && break
    kill -0 "$pid" 2>/dev/null || die "the nfqueue delayer could not start (needs cap_add: [NET_ADMIN])"
    sleep 0.05
  done
  [ -e "$ready" ] || die "netem_nfqueue.py did not become ready"
  # Only this container's own egress on $dev (never loopback); --queue-bypass lets packets through
  # should the delayer ever be gone, instead of cutting the link.
  "$ipt" -t mangle -A OUTPUT -o "$dev" -j NFQUEUE --queue-num "$queue" --queue-bypass ||
    die "$ipt could not add the NFQUEUE rule (needs cap_add: [NET_ADMIN])"
  log "nfqueue delayer (pid $pid) on $dev: delay=${NETEM_DELAY:-0ms} jitter=${NETEM_JITTER:-0ms} loss=${NETEM_LOSS:-0%}"
}

impair() {
  local mode=${NETEM_MODE:-auto} dev=${NETEM_DEV:-eth0}
  local -a args
  mapfile -t args < <(netem_args)
  [ "${#args[@]}" -gt 0 ] || return 0
  [ "$mode" != off ] || { log "NETEM_MODE=off: not applying netem ${args[*]}"; return 0; }
  [ "$(id -u)" = 0 ] || die "netem ${args[*]} requested but the container does not run as root"
  case "$mode" in
    tc)
      local rc=0
      apply_tc "$dev" "${args[@]}" || rc=$?
      case $rc in
        0) ;;
        2) die "this kernel has no netem qdisc (CONFIG_NET_SCH_NETEM); NETEM_MODE=auto or nfqueue uses the user-space delayer" ;;
        *) die "netem ${args[*]} on $dev failed (needs cap_add: [NET_ADMIN])" ;;
      esac ;;
    nfqueue) apply_nfqueue "$dev" ;;
    auto)
      local rc=0
      apply_tc "$dev" "${args[@]}" || rc=$?
      case $rc in
        0) ;;
        2) log "this kernel has no netem qdisc (CONFIG_NET_SCH_NETEM); using the nfqueue delayer"
           apply_nfqueue "$dev" ;;
        *) die "netem ${args[*]} on $dev failed (needs cap_add: [NET_ADMIN])" ;;
      esac ;;
    *) die "NETEM_MODE=$mode: expected auto, tc, nfqueue or off" ;;
  esac
}

route() {
  if [ -n "${SWARM_ROUTER:-}" ]; then
    local ep="connect/endpoints=[\"${SWARM_ROUTER}\"]"
    export ZENOH_CONFIG_OVERRIDE="${ep}${ZENOH_CONFIG_OVERRIDE:+;$ZENOH_CONFIG_OVERRIDE}"
    log "Zenoh router: $SWARM_ROUTER"
  fi
}

graceful() {
  local grace=$1; shift
  local term=0 rc=0 child
  trap 'term=1' TERM INT
  run "$@" &
  child=$!
  # Never `wait` for the command itself while a stop signal may come: a trapped signal that lands as
  # the command ends makes bash lose its exit status (it returns 255). So poll, and wait once it is gone.
  while kill -0 "$child" 2>/dev/null; do
    if [ "$term" = 1 ]; then
      log "stop signal: giving the command ${grace} s to end by itself"
      local deadline=$((SECONDS + grace))
      while kill -0 "$child" 2>/dev/null && [ "$SECONDS" -lt "$deadline" ]; do sleep 0.1; done
      if kill -0 "$child" 2>/dev/null; then
        log "passing SIGTERM on"
        kill -TERM "$child" 2>/dev/null || true
      fi
      term=0 grace=0  # a second stop signal is passed on at once
    fi
    sleep 0.2  # in the foreground: a trap runs after it, never in the middle of a wait
  done
  wait "$child" || rc=$?  # its own status: bash keeps it for a child it reaped meanwhile
  exit "$rc"
}

run() {
  [ "$#" -gt 0 ] || set -- python -m orchestrator --help
  if [ "$(id -u)" != 0 ] || [ "${SWARM_RUN_AS:-}" = root ]; then
    exec "$@"
  fi
  local uid gid
  uid=$(stat -c %u /data 2>/dev/null || echo 0)
  gid=$(stat -c %g /data 2>/dev/null || echo 0)
  if [ "$uid" = 0 ] && [ -d /data ] && [[ "${SWARM_DATA_OWNER:-}" =~ ^[0-9]+:[0-9]+$ ]]; then
    uid=${SWARM_DATA_OWNER%%:*} gid=${SWARM_DATA_OWNER##*:}
    if [ "$uid" != 0 ]; then chown "$uid:$gid" /data; fi
  elif [ "$uid" = 0 ]; then
    uid=$(id -u swarm) gid=$(id -g swarm)
    # A host folder that the Docker daemon created for the bind mount belongs to root.
    if [ -d /data ]; then chown "$uid:$gid" /data; fi
  fi
  if [ "$uid" = "$(id -u swarm)" ]; then export HOME=/home/swarm; else export HOME=/tmp; fi
  own_credentials "$uid" "$gid"
  # SWARM_NICE (the realtime clock's agents): a higher CPU priority, set while still root (it needs
  # CAP_SYS_NICE) and kept across the switch to the unprivileged user.
  if [ -n "${SWARM_NICE:-}" ]; then
    if renice -n "$SWARM_NICE" -p $$ >/dev/null 2>&1; then log "running at nice $SWARM_NICE"
    else log "could not set nice $SWARM_NICE (needs cap_add SYS_NICE): normal priority"; fi
  fi
  exec setpriv --reuid="$uid" --regid="$gid" --clear-groups --inh-caps=-all --bounding-set=-all -- "$@"
}

unpack_credentials() {
  [ -n "${SWARM_CREDENTIALS:-}" ] && [ -f "$SWARM_CREDENTIALS" ] || return 0
  local dir
  dir=$(mktemp -d) # 0700, this user's
  tar -xf "$SWARM_CREDENTIALS" -C "$dir" --no-same-owner --no-same-permissions ||
    die "SWARM_CREDENTIALS=$SWARM_CREDENTIALS is not a credentials archive (tar)"
  UNPACKED_CREDENTIALS=$dir
  export SWARM_CREDENTIALS=$dir
}

own_credentials() {
  [ -n "${SWARM_CREDENTIALS:-}" ] || return 0
  [ -d "$SWARM_CREDENTIALS" ] || die "SWARM_CREDENTIALS=$SWARM_CREDENTIALS is not a folder"
  local copy=/run/swarm-credentials
  rm -rf "$copy"
  mkdir -m 0700 "$copy"
  cp -r "$SWARM_CREDENTIALS"/. "$copy"/
  chmod 0600 "$copy"/*
  chown -R "$1:$2" "$copy"
  [ -z "${UNPACKED_CREDENTIALS:-}" ] || rm -rf "$UNPACKED_CREDENTIALS"
  export SWARM_CREDENTIALS=$copy
}

wait_for() {
  [ -n "${SWARM_WAIT_FOR:-}" ] || return 0
  local t0=$SECONDS
  local scheme=tcp
  [ -z "${SWARM_CREDENTIALS:-}" ] || scheme=tls
  python3 /usr/local/lib/swarm/wait_for_subscriber.py --connect "${SWARM_WAIT_CONNECT:-$scheme/router:7447}" \
    --key "$SWARM_WAIT_FOR" --timeout "${SWARM_WAIT_TIMEOUT:-60}" || die "no subscriber for $SWARM_WAIT_FOR"
  log "$SWARM_WAIT_FOR has a subscriber (waited $((SECONDS - t0)) s)"
}

impair
route
unpack_credentials
wait_for
if [ -n "${SWARM_TERM_GRACE:-}" ]; then
  graceful "$SWARM_TERM_GRACE" "$@"
else
  run "$@"
fi
