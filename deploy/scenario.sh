#!/usr/bin/env bash
# One failure-injection scenario on a loopback cluster (deploy/cluster.sh + deploy/chaos.sh):
#
#   deploy/scenario.sh SCENARIO DIR [AGENTS] [FRAMES]
#
# SCENARIO: kill-one | kill-two-apart | kill-two-adjacent | freeze-resume | kill-and-replace |
#           kill-token-holder | none | freeze-gossip-only (CAF heartbeats off: only the overlay
#           can see the freeze) | freeze-gossip-lan (the same with runtime.gossip = "lan",
#           hashicorp/memberlist's LAN timing; frozen for 12 s) | join-new (an agent not in the config joins through another
#           agent's address) | intruders (two nodes with another cluster key try to join) |
#           kill-data-server | freeze-data-server (3 s) | kill-data-server-and-agent | kill-compositor |
#           kill-data-server-no-copy (the standby's host has no copy of the mesh: it fetches the primary's) |
#           kill-data-server-twice (a second standby ds-3: kill ds, then ds-2 once ds-3 is its standby) |
#           kill-data-server-then-restart-agent (after the takeover an agent is killed and started again,
#           finding the acting data server on the overlay) |
#           kill-data-server-during-join (an agent not in the config joins; the primary dies as it plans) |
#           standby-idle | freeze-resume-standby (issue 16: the config has a standby data server "ds-2", the compositor on
#           its own node "comp" and a standby compositor "comp-2"; standby-idle kills nothing)
# DIR gets cluster.toml, logs/ (node logs, pids, chaos.log with wall-clock ns of each action)
# and out/stats.json (frames, membership events with wall-clock ns). Exit status: the cluster's.
# The mesh is bunny.ply (exact masks, 160x120) unless ECOVE_SCENARIO_MESH names another
# (ECOVE_SCENARIO_MASKS: complement or flattened instead of exact).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
scenario=$1
dir=$2
agents=${3:-4}
frames=${4:-80}
mesh=${ECOVE_SCENARIO_MESH:-bunny.ply}
masks=${ECOVE_SCENARIO_MASKS:-exact}
token=overlap
[ "$scenario" = kill-token-holder ] && token=chain
[ "$scenario" = kill-two-apart ] && [ "$agents" -lt 4 ] && agents=4
mkdir -p "$dir"
# Ports below the ephemeral range (32768-60999 here), from the tests' one allocator.
. "$root/deploy/port-block.sh"
port_block base
{
  printf '[scene]\nmesh = "%s"\nmasks = "%s"\n' "$mesh" "$masks"
  printf '[render]\nwidth = 160\nheight = 120\nframes = %d\ntoken = "%s"\n' "$frames" "$token"
  printf '[output]\npng = false\n'
  printf '[runtime]\nstartup_timeout = 60\n'
  [ "$scenario" = kill-data-server-no-copy ] && printf 'cache_dir = "cache"\n'
  case "$scenario" in
    freeze-gossip-only) printf 'heartbeat_interval = 0\n' ;;
    freeze-gossip-lan) printf 'heartbeat_interval = 0\ngossip = "lan"\nframe_timeout = 60\n' ;;
  esac
  case "$scenario" in
    *data-server* | kill-compositor | standby-idle | freeze-resume-standby)
      printf '[[node]]\nname = "ds"\nroles = ["data-server"]\nport = %d\n' "$base"
      printf '[[node]]\nname = "ds-2"\nroles = ["data-server"]\nport = %d\n' $((base + agents + 2))
      # Its host has no copy of the mesh: it fetches the primary's into the cache folder.
      [ "$scenario" = kill-data-server-no-copy ] && printf 'mesh = "%s"\n' "$dir/no-copy/$mesh"
      # A second standby: after the first took over it becomes that one's standby, and takes over next.
      [ "$scenario" = kill-data-server-twice ] && printf '[[node]]\nname = "ds-3"\nroles = ["data-server"]\nport = %d\n' $((base + agents + 5))
      printf '[[node]]\nname = "comp"\nroles = ["compositor"]\nport = %d\n' $((base + agents + 3))
      printf '[[node]]\nname = "comp-2"\nroles = ["compositor"]\nport = %d\n' $((base + agents + 4))
      ;;
    *) printf '[[node]]\nname = "ds"\nroles = ["data-server", "compositor"]\nport = %d\n' "$base" ;;
  esac
  for a in $(seq "$agents"); do printf '[[node]]\nname = "agent-%d"\nroles = ["agent"]\nport = %d\n' "$a" $((base + a)); done
} >"$dir/cluster.toml"
logs="$dir/logs"
rm -rf "$logs" "$dir/out" "$dir/cache"
ECOVE_LOG_DIR="$logs" "$root/deploy/cluster.sh" "$dir/cluster.toml" --out "$dir/out" >"$dir/cluster.out" 2>&1 &
cluster=$!
chaos="$root/deploy/chaos.sh"
"$chaos" "$logs" wait-ready 120 >/dev/null || { wait "$cluster" || true; cat "$dir/cluster.out" >&2; exit 1; }
# Ring order, as the data server printed it: "cluster ready: N agents in ring order a, b, c".
read -r -a ring <<<"$(grep -m1 'cluster ready' "$logs/ds.log" | sed 's/.*ring order //; s/,//g')"
sleep 1.5 # let a few frames go by
case "$scenario" in
  none) ;;
  kill-one) "$chaos" "$logs" kill "${ring[1]}" ;;
  kill-two-apart) "$chaos" "$logs" kill "${ring[0]}"; "$chaos" "$logs" kill "${ring[2]}" ;;
  kill-two-adjacent) "$chaos" "$logs" kill "${ring[1]}"; "$chaos" "$logs" kill "${ring[2]}" ;;
  freeze-resume | freeze-resume-standby) "$chaos" "$logs" freeze "${ring[1]}"; sleep 2; "$chaos" "$logs" resume "${ring[1]}" ;;
  kill-and-replace) "$chaos" "$logs" kill "${ring[1]}"; sleep 1; "$chaos" "$logs" restart "${ring[1]}" ;;
  kill-token-holder) "$chaos" "$logs" kill-holder ;;
  freeze-gossip-only) "$chaos" "$logs" freeze "${ring[1]}"; sleep 2; "$chaos" "$logs" resume "${ring[1]}" ;;
  freeze-gossip-lan) "$chaos" "$logs" freeze "${ring[1]}"; sleep 12; "$chaos" "$logs" resume "${ring[1]}" ;;
  kill-data-server | kill-data-server-no-copy) "$chaos" "$logs" kill ds ;;
  kill-data-server-then-restart-agent) # after the takeover an agent is killed and started again, no --join
    "$chaos" "$logs" kill ds
    for _ in $(seq 400); do grep -q "every owner set where it was" "$logs/ds-2.log" && break; sleep 0.05; done
    sleep 1
    "$chaos" "$logs" kill "${ring[1]}"
    sleep 1
    "$chaos" "$logs" restart "${ring[1]}" ;;
  kill-data-server-twice) # ds-2 takes over, ds-3 registers with it, then ds-2 goes too
    "$chaos" "$logs" kill ds
    for _ in $(seq 400); do grep -q "standby ds-3 registered" "$logs/ds-2.log" && break; sleep 0.05; done
    sleep 1
    "$chaos" "$logs" kill ds-2 ;;
  kill-compositor) "$chaos" "$logs" kill comp ;;
  kill-data-server-during-join) # the newcomer has joined the data server; the re-plan is on its way
    "$chaos" "$logs" join agent-new "127.0.0.1:$((base + 1))" $((base + agents + 1))
    for _ in $(seq 200); do grep -q "agent agent-new (new) joins" "$logs/ds.log" && break; sleep 0.01; done
    "$chaos" "$logs" kill ds ;;
  standby-idle) ;;
  freeze-data-server) "$chaos" "$logs" freeze ds; sleep 3; "$chaos" "$logs" resume ds ;;
  kill-data-server-and-agent) # at once: the agent is gone before the standby takes over
    "$chaos" "$logs" kill ds &
    k=$!
    "$chaos" "$logs" kill "${ring[1]}"
    wait "$k" ;;
  join-new) "$chaos" "$logs" join agent-new "127.0.0.1:$((base + 1))" $((base + agents + 1)) ;;
  intruders)
    # Same cluster, another key: one knows only an agent's address (gossip), one the config's
    # data server (sealed TCP). Both must fail; the run must not notice.
    ecove=${ECOVE:-$root/build/src/app/ecove}
    "$ecove" keygen --out "$dir/other.key" >/dev/null
    sed 's/^startup_timeout = 60$/startup_timeout = 3\nkey_file = "other.key"/' "$dir/cluster.toml" >"$dir/intruder.toml"
    cp "$dir/intruder.toml" "$dir/intruder-2.toml"
    printf '[[node]]\nname = "intruder-2"\nroles = ["agent"]\nport = %d\n' $((base + agents + 2)) >>"$dir/intruder-2.toml"
    "$ecove" node --config "$dir/intruder.toml" --join "127.0.0.1:$((base + 1))" --id intruder-1 \
      --listen "127.0.0.1:$((base + agents + 1))" >"$logs/intruder-1.log" 2>&1 &
    i1=$!
    "$ecove" node --config "$dir/intruder-2.toml" --id intruder-2 >"$logs/intruder-2.log" 2>&1 &
    i2=$!
    rc1=0 rc2=0
    wait $i1 || rc1=$?
    wait $i2 || rc2=$?
    echo "intruder-1 exit $rc1"
    echo "intruder-2 exit $rc2"
    ;;
  *) echo "deploy/scenario.sh: unknown scenario $scenario" >&2; kill "$cluster"; exit 2 ;;
esac >>"$dir/actions.txt"
rc=0
wait "$cluster" || rc=$?
cat "$dir/cluster.out"
exit $rc
