#!/usr/bin/env bash
# Launches every node of a cluster config as a local process (`ecove node --config F --id NAME`),
# waits until the ring is ready, waits for the run to end, and stops every process it started,
# by PID, on any exit (also Ctrl-C). Exit status: the data server's.
#
#   deploy/cluster.sh CONFIG [ecove node overrides: --out DIR --frames N --mode M --masks K ...]
#
# Environment: ECOVE (the binary, default build/src/app/ecove), ECOVE_LOG_DIR (one log per node
# and a "pids" file of "name pid" lines; default a fresh temporary folder). The config's cluster
# key (runtime.key_file) is made when it does not exist yet.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
if [ $# -lt 1 ]; then
  echo "usage: deploy/cluster.sh CONFIG [overrides]" >&2
  exit 2
fi
config=$1
shift
ecove=${ECOVE:-$root/build/src/app/ecove}
[ -x "$ecove" ] || { echo "deploy/cluster.sh: no $ecove (run deploy/build.sh first)" >&2; exit 2; }
[ -f "$config" ] || { echo "deploy/cluster.sh: no config file $config" >&2; exit 2; }
config=$(cd "$(dirname "$config")" && pwd)/$(basename "$config")
logdir=${ECOVE_LOG_DIR:-$(mktemp -d -t ecove-cluster.XXXXXX)}
mkdir -p "$logdir"
: >"$logdir/pids"
# How to start one more node like these (deploy/chaos.sh restart).
printf '%q ' "$ecove" --config "$config" "$@" >"$logdir/command"
export ECOVE_TRACE_TOKEN=1

names=$("$ecove" node --config "$config" "$@" --list) || exit 2 # the config's error, if any, is printed
ds=$(echo "$names" | head -n1)
# Every node seals its messages with the config's cluster key: make one on first use (never
# overwritten; copy it to the other machines of a real cluster).
key=$("$ecove" node --config "$config" "$@" --key-path)
if [ ! -f "$key" ]; then
  "$ecove" keygen --out "$key" >/dev/null
fi

pids=()
stop_all() {
  local p
  # Nodes started later by deploy/chaos.sh (restart, join) are in the pids file too; a PID
  # there is only ours while its process is still this ecove binary running `node --config
  # $config` (a PID can be reused once its process is gone).
  local exe
  exe=$(readlink -f "$ecove")
  if [ -f "$logdir/pids" ]; then
    while read -r _ p; do
      [ "$(readlink -f "/proc/$p/exe" 2>/dev/null)" = "$exe" ] || continue
      tr '\0' '\n' <"/proc/$p/cmdline" 2>/dev/null | grep -qxF -- "$config" && pids+=("$p")
    done <"$logdir/pids"
  fi
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for _ in $(seq 50); do
    local alive=0
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
    [ $alive -eq 0 ] && break
    sleep 0.1
  done
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
}
trap stop_all EXIT
trap 'exit 130' INT TERM

wait_for() { # file pattern seconds pid
  local i
  for i in $(seq $(($3 * 10))); do
    grep -q "$2" "$1" 2>/dev/null && return 0
    kill -0 "$4" 2>/dev/null || return 1
    sleep 0.1
  done
  return 1
}

for n in $names; do
  "$ecove" node --config "$config" --id "$n" "$@" >"$logdir/$n.log" 2>&1 &
  pids+=($!)
  echo "$n $!" >>"$logdir/pids"
  if [ "$n" = "$ds" ]; then
    ds_pid=$!
    if ! wait_for "$logdir/$n.log" "listening on" 120 "$ds_pid"; then
      echo "deploy/cluster.sh: the data server $n did not start:" >&2
      cat "$logdir/$n.log" >&2
      exit 1
    fi
  fi
done
echo "deploy/cluster.sh: started $(echo "$names" | wc -l) nodes (logs and pids in $logdir)"
if wait_for "$logdir/$ds.log" "cluster ready" 120 "$ds_pid"; then
  echo "deploy/cluster.sh: $(grep -m1 'cluster ready' "$logdir/$ds.log")"
fi
rc=0
wait "$ds_pid" || rc=$?
grep -v '^frame ' "$logdir/$ds.log" | tail -n 5
if [ $rc -ne 0 ]; then
  for n in $names; do
    [ "$n" = "$ds" ] && continue
    grep -H "error" "$logdir/$n.log" >&2 || true
  done
fi
exit $rc
