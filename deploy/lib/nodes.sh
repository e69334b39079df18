# Sourced by deploy/cluster.sh and deploy/chaos.sh: the nodes of a run and how to reach them.
# Needs $logdir (cluster.sh's ECOVE_LOG_DIR). Files there:
#   nodes      `ecove node --list-nodes` of the config: NAME ADDRESS PORT LOCAL SSH_HOST SSH_USER
#              ECOVE [SSH_OPTION...], each field single-quoted (LOCAL: 1 on this machine)
#   pids       "name host pid" per process started (host: the node's address)
#   command    the ecove binary and the overrides, shell-quoted (how to start one more node)
#   followers  "name pid" of the local `ssh ... tail -F` copying a remote node's log to NAME.log
# A remote node runs detached on its host: its log, PID and exit status are REMOTE/NAME.log,
# .pid and .rc there, REMOTE being $logdir/remote (the same path on every host).

remote_dir=$logdir/remote

# Sets node_addr, node_port, node_local (1/0), node_ssh (array: ssh, options, destination) and
# node_ecove for node $1; a node not in the config (join) is local at its pids file address.
node_info() {
  local wanted=$1 line
  node_ssh=()
  node_ecove=""
  node_local=1
  node_addr=$(awk -v n="$wanted" '$1 == n { h = $2 } END { print h }' "$logdir/pids" 2>/dev/null)
  node_port=""
  [ -f "$logdir/nodes" ] || return 0
  while IFS= read -r line; do
    eval "set -- $line" # ecove's own output, every field single-quoted
    [ "$1" = "$wanted" ] || continue
    node_addr=$2 node_port=$3 node_local=$4 node_ecove=$7
    local dest=$5
    [ -n "$6" ] && dest=$6@$5
    shift 7
    node_ssh=(ssh "$@" -- "$dest")
    return 0
  done <"$logdir/nodes"
}

# Runs the shell text $2 on node $1's host (locally: bash -c).
on_host_of() {
  local name=$1 text=$2
  node_info "$name"
  if [ "$node_local" = 1 ]; then bash -c "$text"; else "${node_ssh[@]}" "$text" </dev/null; fi
}

# Helpers sent to a remote host with their definitions (declare -f): bash there too.
# node_ours PID CONFIG: the process runs `node --config CONFIG` (a PID can be reused).
node_ours() {
  [ -r "/proc/$1/cmdline" ] && tr '\0' '\n' <"/proc/$1/cmdline" 2>/dev/null | grep -qxF -- "$2"
}
# node_bound PID ADDR PORT SECONDS: waits until PID holds a UDP socket bound to ADDR:PORT (0),
# PID is gone (1) or SECONDS pass (2). /proc/PID/net/udp lists the sockets of PID's network
# namespace, addresses as hex of the address in host byte order (x86: 10.77.0.11 is 0B004D0A).
node_bound() {
  local pid=$1 port=$3 secs=$4 want any i inode
  local IFS=.
  # shellcheck disable=SC2086
  set -- $2
  want=$(printf '%02X%02X%02X%02X:%04X' "$4" "$3" "$2" "$1" "$port")
  any=$(printf '00000000:%04X' "$port")
  unset IFS
  for i in $(seq $((secs * 10))); do
    kill -0 "$pid" 2>/dev/null || return 1
    for inode in $(awk -v w="$want" -v a="$any" '$2 == w || $2 == a { print $10 }' "/proc/$pid/net/udp" 2>/dev/null); do
      ls -l "/proc/$pid/fd" 2>/dev/null | grep -qF "socket:[$inode]" && return 0
    done
    sleep 0.1
  done
  return 2
}

# start_node NAME ARGS...: starts `ECOVE node ARGS... --id NAME` on the node's host, appends
# "name host pid" to pids and sets started_pid. Remote: detached (setsid), log streamed to
# NAME.log. Not in a subshell: a local node must be this shell's child (wait gives its status).
start_node() {
  local name=$1 p
  shift
  node_info "$name"
  if [ "$node_local" = 1 ]; then
    "$ecove" node "$@" --id "$name" >>"$logdir/$name.log" 2>&1 &
    p=$!
  else
    local exe=${node_ecove:-$ecove} base=$remote_dir/$name env=(env ECOVE_TRACE_TOKEN=1)
    [ -z "${ECOVE_MESH_DIR:-}" ] || env+=("ECOVE_MESH_DIR=$ECOVE_MESH_DIR")
    # The wrapper writes the node's PID, waits for it and writes its exit status.
    local text
    text="mkdir -p $(printf %q "$remote_dir") && cd $(printf %q "$PWD") 2>/dev/null || cd /; rm -f $(printf %q "$base").pid $(printf %q "$base").rc
setsid sh -c 'b=\$1; shift; \"\$@\" >>\"\$b.log\" 2>&1 </dev/null & echo \$! >\"\$b.pid\"; wait \$!; echo \$? >\"\$b.rc\"' sh $(printf '%q ' "$base" "${env[@]}" "$exe" node "$@" --id "$name") >/dev/null 2>&1 </dev/null &
for i in \$(seq 200); do [ -s $(printf %q "$base").pid ] && break; sleep 0.05; done; cat $(printf %q "$base").pid"
    p=$("${node_ssh[@]}" "$text" </dev/null) || { echo "deploy/cluster.sh: node $name: ssh to ${node_ssh[*]: -1} failed" >&2; return 1; }
    [[ "$p" =~ ^[0-9]+$ ]] || { echo "deploy/cluster.sh: node $name on ${node_ssh[*]: -1}: no PID from the remote start ($p)" >&2; return 1; }
    # Copy of the remote log, live (kill-holder reads it); tail ends when the node does. An
    # earlier copier of this name is stopped first (it rewrites the file from its start).
    local old
    old=$(awk -v n="$name" '$1 == n { p = $2 } END { print p }' "$logdir/followers" 2>/dev/null)
    [ -z "$old" ] || kill "$old" 2>/dev/null || true
    "${node_ssh[@]}" "tail -n +1 -F --pid=$p $(printf %q "$base.log") 2>/dev/null" >"$logdir/$name.log" 2>/dev/null </dev/null &
    echo "$name $!" >>"$logdir/followers"
  fi
  echo "$name $node_addr $p" >>"$logdir/pids"
  started_pid=$p
}

# signal_node NAME SIGNAL: to the node's last process, on its host. Prints "PID WALL_NS", the
# wall clock (ns) read on that host just before the signal: an ssh session's setup (hundreds of
# ms over a slow link) is not counted as detection time.
signal_node() {
  local name=$1 sig=$2 p t
  p=$(awk -v n="$name" '$1 == n { p = $3 } END { if (p) print p }' "$logdir/pids")
  [ -n "$p" ] || { echo "deploy/chaos.sh: no node $name in $logdir/pids" >&2; return 1; }
  # Exit 3 there: the process is gone (a finished cluster, a node already dead), said in words.
  local rc=0
  t=$(on_host_of "$name" "kill -0 $p 2>/dev/null || exit 3; date +%s%N; kill -$sig $p") || rc=$?
  if [ $rc -eq 3 ]; then
    echo "deploy/chaos.sh: $name (pid $p) is not running: its cluster has ended, or it died" >&2
    return 1
  fi
  [ $rc -eq 0 ] || { echo "deploy/chaos.sh: could not signal $name (pid $p): exit $rc" >&2; return 1; }
  echo "$p $t"
}
