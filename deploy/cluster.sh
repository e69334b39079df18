#!/usr/bin/env bash
# Launches every node of a cluster config (`ecove node --config F --id NAME`): a node whose host is
# this machine (loopback or an address of one of its interfaces) as a local process, any other
# over ssh ([ssh] and the node's ssh_user/ssh_options in the config; the config, its cluster key
# and the ecove binary at the same paths there: config and key are copied with scp when missing).
# Checks that every node is up (its process holds its UDP port) and refuses, naming the node, its
# host and its error, when one is not; waits until the ring is ready, waits for the run to end,
# and stops every process it started, on every host, by PID, on any exit (also Ctrl-C).
# Exit status: the data server's.
#
#   deploy/cluster.sh CONFIG [ecove node overrides: --out DIR --frames N --mode M --masks K ...]
#
# Environment: ECOVE (the binary, default build/src/app/ecove), ECOVE_LOG_DIR (one log per node,
# remote nodes' copied from their hosts, and the files deploy/lib/nodes.sh describes: "pids" has
# "name host pid" lines; default a fresh temporary folder). The config's cluster key
# (runtime.key_file) is made when it does not exist yet.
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
logdir=$(cd "$logdir" && pwd)
: >"$logdir/pids"
: >"$logdir/followers"
# shellcheck source=deploy/lib/nodes.sh
. "$root/deploy/lib/nodes.sh"
# How to start one more node like these (deploy/chaos.sh restart).
printf '%q ' "$ecove" --config "$config" "$@" >"$logdir/command"
export ECOVE_TRACE_TOKEN=1

"$ecove" node --config "$config" "$@" --list-nodes >"$logdir/nodes" || exit 2 # the config's error, if any, is printed
names=$("$ecove" node --config "$config" "$@" --list)
ds=$(echo "$names" | head -n1)
standbys=$("$ecove" node --config "$config" "$@" --list-standbys)
# The live view is served where frames are composited: --serve goes to that node only.
compositor=$("$ecove" node --config "$config" "$@" --list-compositor)
without_serve=()
skip=0
for a in "$@"; do
  if [ $skip = 1 ]; then skip=0; continue; fi
  case "$a" in
    --serve) skip=1 ;;
    --serve=*) ;;
    *) without_serve+=("$a") ;;
  esac
done
# Every node seals its messages with the config's cluster key: make one on first use (never
# overwritten; copy it to the other machines of a real cluster).
# Remote hosts of the config (node names whose host is not this machine), each once.
remote_names=()
declare -A seen_host=()
read_remote() { # in a function: its set -- leaves the script's arguments (the overrides) alone
  local line
  while IFS= read -r line; do
    eval "set -- $line"
    if [ "$4" = 0 ]; then
      remote_names+=("$1")
      if [ -n "$6" ]; then seen_host[$6@$5]=1; else seen_host[$5]=1; fi
    fi
  done <"$logdir/nodes"
}
read_remote
key=$("$ecove" node --config "$config" "$@" --key-path)
if [ ! -f "$key" ]; then
  "$ecove" keygen --out "$key" >/dev/null
fi
# Each remote host needs the config and the key at the same paths (and the ecove binary): copied
# when missing, never overwritten; a host where the binary is missing is an error, named.
for n in "${remote_names[@]}"; do
  node_info "$n"
  host=${node_ssh[*]: -1}
  [ -n "${seen_host[$host]:-}" ] || continue
  seen_host[$host]=""
  exe=${node_ecove:-$ecove}
  missing=$("${node_ssh[@]}" "for f in $(printf '%q ' "$config" "$key"); do [ -f \"\$f\" ] || echo \"\$f\"; done; [ -x $(printf %q "$exe") ] || echo no-binary" </dev/null) ||
    { echo "deploy/cluster.sh: node $n: cannot reach $host by ssh (${node_ssh[*]})" >&2; exit 1; }
  for f in $missing; do
    if [ "$f" = no-binary ]; then
      echo "deploy/cluster.sh: node $n: no executable $exe on $host ([ssh] ecove in the config names the path there)" >&2
      exit 1
    fi
    scp_opts=("${node_ssh[@]:1:${#node_ssh[@]}-3}") # the ssh options: ssh OPTIONS -- DEST
    "${node_ssh[@]}" "mkdir -p $(printf %q "$(dirname "$f")")" </dev/null
    scp -q -p "${scp_opts[@]}" "$f" "$host:$f" || { echo "deploy/cluster.sh: node $n: cannot copy $f to $host" >&2; exit 1; }
    echo "deploy/cluster.sh: copied $f to $host"
  done
done


pids=()
stop_all() {
  trap - INT TERM
  local p name host
  # Nodes started later by deploy/chaos.sh (restart, join) are in the pids file too; a PID
  # there is only ours while its process is still this ecove binary running `node --config
  # $config` (a PID can be reused once its process is gone).
  local exe
  exe=$(readlink -f "$ecove")
  declare -A remote_pids=()
  if [ -f "$logdir/pids" ]; then
    while read -r name host p; do
      node_info "$name"
      if [ "$node_local" = 0 ]; then
        remote_pids[$name]="${remote_pids[$name]:-} $p"
        continue
      fi
      [ "$(readlink -f "/proc/$p/exe" 2>/dev/null)" = "$exe" ] || continue
      node_ours "$p" "$config" && pids+=("$p")
    done <"$logdir/pids"
  fi
  # Remote nodes: TERM, up to 5 s, KILL, one ssh per node (in parallel); then their logs.
  local stoppers=()
  for name in "${!remote_pids[@]}"; do
    node_info "$name"
    "${node_ssh[@]}" "$(declare -f node_ours); for p in ${remote_pids[$name]}; do node_ours \$p $(printf %q "$config") && kill -TERM \$p; done 2>/dev/null
      for i in \$(seq 50); do a=0; for p in ${remote_pids[$name]}; do node_ours \$p $(printf %q "$config") && a=1; done; [ \$a = 0 ] && break; sleep 0.1; done
      for p in ${remote_pids[$name]}; do node_ours \$p $(printf %q "$config") && kill -KILL \$p; done 2>/dev/null; true" </dev/null &
    stoppers+=($!)
  done
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for _ in $(seq 50); do
    local alive=0
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
    [ $alive -eq 0 ] && break
    sleep 0.1
  done
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  for p in "${stoppers[@]}"; do wait "$p" 2>/dev/null || true; done
  # The log copiers end with their nodes (tail --pid checks each second); then the whole logs.
  while read -r name p; do kill "$p" 2>/dev/null || true; done <"$logdir/followers"
  for name in "${!remote_pids[@]}"; do
    node_info "$name"
    "${node_ssh[@]}" "cat $(printf %q "$remote_dir/$name.log")" </dev/null >"$logdir/$name.log.new" 2>/dev/null &&
      mv "$logdir/$name.log.new" "$logdir/$name.log" ||
      { rm -f "$logdir/$name.log.new"; echo "deploy/cluster.sh: could not copy $name's log from ${node_ssh[*]: -1} (kept the live copy)" >&2; }
  done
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

# Why node $1 (PID $2) is not up: its last error line, or its log's end.
not_up() {
  local why
  node_info "$1"
  if [ "$node_local" = 1 ]; then
    why=$(grep -h 'error' "$logdir/$1.log" 2>/dev/null | tail -n1 || true)
    [ -n "$why" ] || why=$(tail -n 3 "$logdir/$1.log" 2>/dev/null || true)
  else
    why=$("${node_ssh[@]}" "grep -h error $(printf %q "$remote_dir/$1.log") | tail -n1 || tail -n 3 $(printf %q "$remote_dir/$1.log")" </dev/null 2>&1 || true)
  fi
  echo "deploy/cluster.sh: node $1 on $node_addr:$node_port did not start ($3): ${why:-no output}" >&2
}

declare -A pid_of=()
for n in $names; do
  rm -f "$logdir/$n.log"
  if [ "$n" = "$compositor" ]; then start_node "$n" --config "$config" "$@" || exit 1
  else start_node "$n" --config "$config" ${without_serve[@]+"${without_serve[@]}"} || exit 1; fi
  p=$started_pid
  pid_of[$n]=$p
  node_info "$n"
  [ "$node_local" = 1 ] && pids+=("$p")
  if [ "$n" = "$ds" ]; then
    ds_pid=$p
    if [ "$node_local" = 1 ] && ! wait_for "$logdir/$n.log" "listening on" 120 "$ds_pid"; then
      not_up "$n" "$p" "it ended or said nothing for 120 s"
      exit 1
    fi
  fi
done
# Up: each node's process holds its UDP port (the gossip socket, bound before anything else).
for n in $names; do
  node_info "$n"
  st=0
  if [ "$node_local" = 1 ]; then
    node_bound "${pid_of[$n]}" "$node_addr" "$node_port" 60 || st=$?
  else
    "${node_ssh[@]}" "$(declare -f node_bound); node_bound ${pid_of[$n]} $node_addr $node_port 60" </dev/null || st=$?
  fi
  case $st in
    0) ;;
    1)
      # Ended: fine only when it had come up (a short run can be over before this check).
      pat='joined the data server\|listening on'
      if [ "$node_local" = 1 ]; then grep -q "$pat" "$logdir/$n.log" && continue
      else "${node_ssh[@]}" "grep -q '$pat' $(printf %q "$remote_dir/$n.log")" </dev/null && continue; fi
      not_up "$n" "${pid_of[$n]}" "its process ended"; exit 1 ;;
    2) not_up "$n" "${pid_of[$n]}" "no UDP socket at its port after 60 s"; exit 1 ;;
    *) not_up "$n" "${pid_of[$n]}" "cannot check its host by ssh: status $st"; exit 1 ;;
  esac
done
echo "deploy/cluster.sh: started $(echo "$names" | wc -l) nodes, ${#remote_names[@]} of them over ssh (logs and pids in $logdir)"
node_info "$ds"
rc=0
if [ "$node_local" = 1 ] && wait_for "$logdir/$ds.log" "cluster ready" 120 "$ds_pid"; then
  echo "deploy/cluster.sh: $(grep -m1 'cluster ready' "$logdir/$ds.log")"
fi
# The live view's address, on the terminal (the compositor's node logs it when it serves one).
view=$(grep -h -m1 ': live view at ' "$logdir/$compositor.log" 2>/dev/null || true)
[ -z "$view" ] || echo "deploy/cluster.sh: ${view#node }"
# Until the run ends: the compositor's frame progress and the membership events, as the data
# server's node logs them (a remote node's log is copied here as it grows).
progress_log="$logdir/$ds.log"
[ "$compositor" = "$ds" ] || progress_log="$logdir/$compositor.log $logdir/$ds.log"
# shellcheck disable=SC2086
(tail -q -n +1 -F --pid=$$ $progress_log 2>/dev/null |
  grep --line-buffered -E '^frame [0-9]+(/[0-9]+)?$|(lost|joins|took over|taking over)[ (;]' |
  sed -u 's/^/deploy\/cluster.sh: /') &
follower=$!
# Sets ds_rc and succeeds once data-server node $1 has ended (locally: reaped; remotely: its
# wrapper's .rc file).
ds_ended() {
  local p=${pid_of[$1]} out
  node_info "$1"
  if [ "$node_local" = 1 ]; then
    if [ -e "/proc/$p" ] && ! grep -q '^State:[[:space:]]*Z' "/proc/$p/status" 2>/dev/null; then return 1; fi
    ds_rc=0
    wait "$p" 2>/dev/null || ds_rc=$?
    return 0
  fi
  out=$("${node_ssh[@]}" "if kill -0 $p 2>/dev/null; then echo running; else sleep 0.2; cat $(printf %q "$remote_dir/$1.rc") 2>/dev/null || echo 1; fi" </dev/null) || out=1
  [ "$out" != running ] || return 1
  ds_rc=$out
}
if [ -z "$standbys" ]; then
  if [ "$node_local" = 1 ]; then
    wait "$ds_pid" 2>/dev/null || rc=$? # 2>: not bash's "Killed" notices of nodes chaos.sh killed
    [ "$rc" -le 128 ] || echo "deploy/cluster.sh: the data server $ds ended by signal $((rc - 128)) ($(kill -l $((rc - 128)) 2>/dev/null || echo ?))" >&2
  else
    # A remote data server: wait on its host for its exit status (its wrapper's .rc file).
    rc=$("${node_ssh[@]}" "while kill -0 $ds_pid 2>/dev/null; do sleep 0.5; done; sleep 0.2; cat $(printf %q "$remote_dir/$ds.rc") 2>/dev/null || echo 1" </dev/null) || rc=1
  fi
else
  # With standby data servers (issue 16) each ends with the run's status unless killed, and the
  # run's is the status of the data server that ended last (one that took over outlives the
  # primary it replaced): every data server, local or remote, looked at twice a second.
  running=("$ds" $standbys)
  while [ ${#running[@]} -gt 0 ]; do
    still=()
    for n in "${running[@]}"; do
      if ds_ended "$n"; then rc=$ds_rc; else still+=("$n"); fi
    done
    running=("${still[@]}")
    [ ${#running[@]} -eq 0 ] || sleep 0.5
  done
fi
kill "$follower" 2>/dev/null || true
pkill -P "$follower" 2>/dev/null || true
wait "$follower" 2>/dev/null || true
# The compositor's summary (frames, accuracy, what it wrote), not the gossip goodbyes after it.
summary=$(grep -hE '^[^ ]+: ([0-9]+ frames,|against the |wrote )' "$logdir/$ds.log" 2>/dev/null || true)
if [ -n "$summary" ]; then echo "$summary"; else grep -v '^frame ' "$logdir/$ds.log" | tail -n 5; fi
echo "deploy/cluster.sh: every node's log is in $logdir"
if [ $rc -ne 0 ]; then
  for n in $names; do
    [ "$n" = "$ds" ] && continue
    grep -H "error" "$logdir/$n.log" >&2 || true
  done
fi
exit $rc
