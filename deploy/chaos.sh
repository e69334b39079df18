#!/usr/bin/env bash
# Failure injection on a cluster started by deploy/cluster.sh (its ECOVE_LOG_DIR):
#
#   deploy/chaos.sh LOGDIR kill NAME       # kill -9 the node's process
#   deploy/chaos.sh LOGDIR freeze NAME     # SIGSTOP: the socket stays open, nothing answers
#   deploy/chaos.sh LOGDIR resume NAME     # SIGCONT
#   deploy/chaos.sh LOGDIR restart NAME    # start the node again (same config and overrides)
#   deploy/chaos.sh LOGDIR join NAME SEED PORT  # start a new agent, not in the config, that knows
#                                          # only SEED (host:port of any member); it listens on PORT
#   deploy/chaos.sh LOGDIR kill-holder     # kill -9 the agent holding the frame token (chain mode)
#   deploy/chaos.sh LOGDIR wait-ready [S]  # wait until the ring is ready (S seconds, default 60)
#
#   deploy/chaos.sh LOGDIR link-down NAME  # test LAN: the node's host loses its link (ECOVE_TESTLAN,
#   deploy/chaos.sh LOGDIR link-up NAME    # the LAN's name: deploy/testlan.sh link ... down|up)
#   deploy/chaos.sh LOGDIR partition NAME  # test LAN: the host's bridge port stops forwarding (silent)
#   deploy/chaos.sh LOGDIR heal NAME       # test LAN: forwarding again
#
# Each action appends "action name pid wall_ns" to LOGDIR/chaos.log (wall clock, ns) and prints it.
# A node on another host (deploy/cluster.sh started it over ssh) is signalled and restarted there,
# through ssh; run this on the machine where cluster.sh runs (its "local" is this machine's).
# The test LAN actions run testlan.sh, which needs the root namespace: with ECOVE_TESTLAN_CMD
# (for example "nsenter -t 1 -n") they go through it when this script runs inside a host.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
logdir=$1
[ ! -d "$logdir" ] || logdir=$(cd "$logdir" && pwd) # as cluster.sh wrote it (remote paths)
action=$2
name=${3:-}
# shellcheck source=deploy/lib/nodes.sh
. "$root/deploy/lib/nodes.sh"
pid_of() { awk -v n="$1" '$1 == n { p = $3 } END { if (p) print p }' "$logdir/pids"; }
host_of() { # the test LAN host (hK) of node $1, from its address 10.77.0.(10+K)
  node_info "$1"
  [[ "$node_addr" =~ ^10\.77\.0\.([0-9]+)$ ]] || { echo "deploy/chaos.sh: $1 is at $node_addr, not on a test LAN" >&2; exit 2; }
  echo "h$((BASH_REMATCH[1] - 10))"
}
lan() {
  [ -n "${ECOVE_TESTLAN:-}" ] || { echo "deploy/chaos.sh: $action needs ECOVE_TESTLAN (the test LAN's name)" >&2; exit 2; }
  # shellcheck disable=SC2086
  ${ECOVE_TESTLAN_CMD:-} "$root/deploy/testlan.sh" "$@"
}
# The wall-clock time is taken just before the action (so a detection is never earlier).
record() { local line="$1 $2 $3 $4"; echo "$line" >>"$logdir/chaos.log"; echo "$line"; }
case "$action" in
  kill | freeze | resume)
    # "PID WALL_NS" (signal_node); a failure there ends this script under set -e.
    # A node that is not running was said in words: exit 1 with nothing left behind.
    signal_node "$name" "$(case $action in kill) echo KILL ;; freeze) echo STOP ;; resume) echo CONT ;; esac)" \
      >"$logdir/.signalled.$$" || { rm -f "$logdir/.signalled.$$"; exit 1; }
    read -r p t <"$logdir/.signalled.$$"; rm -f "$logdir/.signalled.$$"
    record "$action" "$name" "$p" "$t" ;;
  link-down | link-up | partition | heal)
    h=$(host_of "$name")
    p=$(pid_of "$name")
    t=$(date +%s%N)
    case "$action" in
      link-down) lan link "$ECOVE_TESTLAN" "$h" down ;;
      link-up) lan link "$ECOVE_TESTLAN" "$h" up ;;
      partition) lan partition "$ECOVE_TESTLAN" "$h" on ;;
      heal) lan partition "$ECOVE_TESTLAN" "$h" off ;;
    esac
    record "$action" "$name" "$p" "$t"
    ;;
  restart)
    # shellcheck disable=SC2046
    eval "set -- $(cat "$logdir/command")"
    ecove=$1
    shift
    t=$(date +%s%N)
    # Local: the node outlives this script (cluster.sh stops it by its pids file entry).
    start_node "$name" "$@"
    record restart "$name" "$started_pid" "$t"
    ;;
  join)
    seed=$4
    port=$5
    # shellcheck disable=SC2046
    eval "set -- $(cat "$logdir/command")"
    ecove=$1
    shift
    t=$(date +%s%N)
    "$ecove" node "$@" --join "$seed" --id "$name" --listen "127.0.0.1:$port" >>"$logdir/$name.log" 2>&1 &
    echo "$name 127.0.0.1 $!" >>"$logdir/pids"
    record join "$name" $! "$t"
    ;;
  kill-holder)
    # Agents log "token F held" when they start rendering frame F and "token F passed" when they
    # pass it on (ECOVE_TRACE_TOKEN=1, set by cluster.sh); the holder's last token line is "held".
    for _ in $(seq 500); do
      for log in "$logdir"/*.log; do
        n=$(basename "$log" .log)
        last=$(grep '^token ' "$log" 2>/dev/null | tail -n1 || true)
        if [[ "$last" == *held ]]; then
          signal_node "$n" KILL >"$logdir/.signalled.$$"
          read -r p t <"$logdir/.signalled.$$"; rm -f "$logdir/.signalled.$$"
          record kill-holder "$n" "$p" "$t"
          exit 0
        fi
      done
      sleep 0.01
    done
    if ! grep -q '^token ' "$logdir"/*.log 2>/dev/null; then
      echo "deploy/chaos.sh: no agent logged a token: kill-holder needs the chain token (--token chain," \
        "render.token = \"chain\"); with overlap tokens, the default, several agents render at once" >&2
    else
      echo "deploy/chaos.sh: no agent held the token in 5 s" >&2
    fi
    exit 1
    ;;
  wait-ready)
    for _ in $(seq $((${3:-60} * 20))); do
      ds=$(head -n1 "$logdir/pids" 2>/dev/null | cut -d' ' -f1 || true)
      [ -n "$ds" ] && grep -q "cluster ready" "$logdir/$ds.log" 2>/dev/null && exit 0
      sleep 0.05
    done
    echo "deploy/chaos.sh: the ring did not become ready" >&2
    exit 1
    ;;
  *) echo "usage: deploy/chaos.sh LOGDIR kill|freeze|resume|restart|link-down|link-up|partition|heal NAME | kill-holder | wait-ready [S]" >&2; exit 2 ;;
esac
