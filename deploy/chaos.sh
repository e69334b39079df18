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
# Each action appends "action name pid wall_ns" to LOGDIR/chaos.log (wall clock, ns) and prints it.
set -euo pipefail
logdir=$1
action=$2
name=${3:-}
pid_of() { awk -v n="$1" '$1 == n { p = $2 } END { if (p) print p }' "$logdir/pids"; }
# The wall-clock time is taken just before the action (so a detection is never earlier).
record() { local line="$1 $2 $3 $4"; echo "$line" >>"$logdir/chaos.log"; echo "$line"; }
case "$action" in
  kill) p=$(pid_of "$name"); t=$(date +%s%N); kill -KILL "$p"; record kill "$name" "$p" "$t" ;;
  freeze) p=$(pid_of "$name"); t=$(date +%s%N); kill -STOP "$p"; record freeze "$name" "$p" "$t" ;;
  resume) p=$(pid_of "$name"); t=$(date +%s%N); kill -CONT "$p"; record resume "$name" "$p" "$t" ;;
  restart)
    # shellcheck disable=SC2046
    eval "set -- $(cat "$logdir/command")"
    ecove=$1
    shift
    t=$(date +%s%N)
    "$ecove" node "$@" --id "$name" >>"$logdir/$name.log" 2>&1 &
    echo "$name $!" >>"$logdir/pids"
    record restart "$name" $! "$t"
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
    echo "$name $!" >>"$logdir/pids"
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
          p=$(pid_of "$n")
          t=$(date +%s%N)
          kill -KILL "$p"
          record kill-holder "$n" "$p" "$t"
          exit 0
        fi
      done
      sleep 0.01
    done
    echo "deploy/chaos.sh: no agent held the token" >&2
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
  *) echo "usage: deploy/chaos.sh LOGDIR kill|freeze|resume|restart NAME | kill-holder | wait-ready [S]" >&2; exit 2 ;;
esac
