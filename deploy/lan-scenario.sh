#!/usr/bin/env bash
# A cluster on a test LAN (deploy/testlan.sh): the data server and compositor on h1 (with
# --compositor own: the compositor alone on h2), one agent on each other host. deploy/cluster.sh runs inside h1, so the agents really start over ssh. One
# fault (optional) hits the host of the second agent in ring order 1.5 s after the ring is ready;
# join instead starts an agent that is not in the config on one more host, over ssh from the launcher,
# with the first agent's address as its seed. With --launcher own, cluster.sh (and chaos.sh) run
# on one more host that holds no node, so every node, the data server too, starts over ssh.
# Every frame must be written, in order, and equal to the single-node reference (exact masks,
# the default here) or, with approximate masks (the config's default is complement), byte for
# byte equal to the same config run in one process (`ecove cluster`; fault none only: a takeover
# re-plans the masks); then every namespace and process of the LAN is gone (checked).
#
#   deploy/lan-scenario.sh DIR [--hosts H] [--delay MS] [--loss PCT] [--rate MBIT]
#                          [--fault none|kill|freeze|link-down|partition|join] [--frames N] [--mesh M]
#                          [--masks exact|complement|flattened] [--connection-timeout MS] [--window N]
#                          [--compositor ds|own] [--direct-links true|false] [--tokens K] [--gossip fast|lan]
#                          [--startup-timeout S] [--launcher h1|own] [--standby no|yes|no-copy]
#
# --standby yes (issue 16): a standby data server ds-2 on h3 and the compositor alone on h2
# (agents from h4 on); --fault kill-ds then kills the primary data server on h1. --standby no-copy:
# the same, ds-2's host has no copy of the mesh (its node's mesh names a missing file): it fetches
# the primary's over the LAN into DIR/cache.
#
# H: 2 to 17 hosts (default 4: 3 agents). Shaping applies to every host (delay and loss each way,
# see testlan.sh). freeze, link-down and partition last 2 s (ECOVE_LAN_FAULT_S). The agents'
# hosts are named h2..hH in the config (resolved through the LAN's /etc/hosts). DIR gets
# cluster.toml, logs/, out/stats.json and cluster.out. Exit status 0 when all checks pass.
# runtime.connection_timeout is the config's default unless --connection-timeout is given.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
me=deploy/lan-scenario.sh
die() { echo "$me: $*" >&2; exit 2; }
[ $# -ge 1 ] || die "usage: $me DIR [--hosts H] [--delay MS] [--loss PCT] [--rate MBIT] [--fault F] [--frames N] [--mesh M]"
dir=$1
shift
hosts=4 fault=none frames=150 mesh=bunny.ply shaping=() conn_timeout="" masks=exact window="" compositor=ds direct="" tokens="" gossip="" startup=60 launcher=h1 standby=no
while [ $# -gt 0 ]; do
  [ $# -ge 2 ] || die "$1 needs a value"
  case "$1" in
    --hosts) hosts=$2 ;;
    --delay | --loss | --rate) shaping+=("$1" "$2") ;;
    --fault) fault=$2 ;;
    --frames) frames=$2 ;;
    --mesh) mesh=$2 ;;
    --connection-timeout) conn_timeout=$2 ;;
    --masks) masks=$2 ;;
    --window) window=$2 ;; # runtime.window: frames in flight
    --compositor) compositor=$2 ;;
    --direct-links) direct=$2 ;; # runtime.direct_links
    --tokens) tokens=$2 ;;       # runtime.tokens: frame tokens going round the ring at once
    --gossip) gossip=$2 ;;       # runtime.gossip
    --startup-timeout) startup=$2 ;;
    --launcher) launcher=$2 ;;
    --standby) standby=$2 ;;
    *) die "unknown option $1" ;;
  esac
  shift 2
done
[[ "$hosts" =~ ^[0-9]+$ ]] && [ "$hosts" -ge 2 ] && [ "$hosts" -le 17 ] || die "--hosts $hosts: expected 2 to 17"
[[ "$frames" =~ ^[0-9]+$ ]] && [ "$frames" -ge 1 ] || die "--frames $frames: expected a positive integer"
case "$standby" in no) ;; yes | no-copy) compositor=own ;; *) die "--standby $standby: expected no, yes or no-copy" ;; esac
case "$compositor" in ds) first_agent=2 ;; own) first_agent=3 ;; *) die "--compositor $compositor: expected ds or own" ;; esac
[ "$standby" = no ] || first_agent=4
[ "$hosts" -ge "$first_agent" ] || die "--hosts $hosts: --compositor own needs 3 hosts at least"
extra=0
[ "$fault" != join ] || extra=$((extra + 1))
[ "$launcher" != own ] || extra=$((extra + 1))
[ $((hosts + extra)) -le 17 ] || die "--hosts $hosts: with --fault join and --launcher own, 17 hosts in all at most"
case "$direct" in "" | true | false) ;; *) die "--direct-links $direct: expected true or false" ;; esac
case "$gossip" in "" | fast | lan) ;; *) die "--gossip $gossip: expected fast or lan" ;; esac
case "$launcher" in h1 | own) ;; *) die "--launcher $launcher: expected h1 or own" ;; esac
case "$fault" in none | kill | freeze | link-down | partition | join) ;; kill-ds) [ "$standby" != no ] || die "--fault kill-ds needs --standby yes or no-copy" ;; *) die "--fault $fault: expected none, kill, freeze, link-down, partition, join or kill-ds" ;; esac
case "$masks" in exact) ;; complement | flattened) [ "$fault" = none ] || die "--masks $masks: only with --fault none (a takeover re-plans approximate masks, so no one-process run shows the same pixels)" ;; *) die "--masks $masks: expected exact, complement or flattened" ;; esac
ecove=${ECOVE:-$root/build/src/app/ecove}
[ -x "$ecove" ] || die "no $ecove (run deploy/build.sh first)"
ecove=$(readlink -f "$ecove")
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
rm -rf "$dir/logs" "$dir/out" "$dir/remote"
lan=l$(($$ % 10000000)) # namespace names: 8 characters at most
testlan=$root/deploy/testlan.sh

# Teardown on every exit; then nothing of this LAN may be left.
leftovers() {
  local left=""
  ip netns list | grep -q "^$lan-" && left+=" namespaces:$(ip netns list | awk -v l="^$lan-" '$1 ~ l { printf " %s", $1 }')"
  local p
  for p in $(pgrep -f -- "$dir/cluster.toml" || true); do left+=" process $p ($(tr '\0' ' ' <"/proc/$p/cmdline" 2>/dev/null | cut -c1-80))"; done
  for p in $(pgrep -f -- "/run/ecove-testlan/$lan/" || true); do left+=" process $p ($(tr '\0' ' ' <"/proc/$p/cmdline" 2>/dev/null | cut -c1-80))"; done
  [ -e "/run/ecove-testlan/$lan" ] && left+=" /run/ecove-testlan/$lan"
  echo "$left"
}
finish() {
  local rc=$?
  trap - EXIT
  "$testlan" down "$lan" >/dev/null 2>&1 || true
  local left
  left=$(leftovers)
  if [ -n "$left" ]; then
    echo "$me: FAIL: left after teardown:$left" >&2
    rc=1
  else
    echo "$me: teardown clean (no namespace, ecove, sshd or nfq_delay process of LAN $lan left)"
  fi
  exit $rc
}
trap finish EXIT
trap 'exit 130' INT TERM

lan_hosts=$((hosts + extra)) # the newcomer's host (join), then the launcher's (own): not in the config
"$testlan" up "$lan" "$lan_hosts"
launch_host=h1
[ "$launcher" != own ] || launch_host=h$lan_hosts
[ ${#shaping[@]} -eq 0 ] || "$testlan" shape "$lan" "${shaping[@]}"

base=4700 # each host has its own port space: every node can use the same port
{
  printf '[scene]\nmesh = "%s"\nmasks = "%s"\n' "$mesh" "$masks"
  printf '[render]\nwidth = 160\nheight = 120\nframes = %d\n' "$frames"
  if [ "$masks" = exact ]; then printf '[output]\npng = false\n'; else printf '[output]\npng = true\nreference = false\n'; fi
  printf '[runtime]\nstartup_timeout = %s\n' "$startup"
  [ -z "$conn_timeout" ] || printf 'connection_timeout = %s\n' "$conn_timeout"
  [ -z "$window" ] || printf 'window = %s\n' "$window"
  [ -z "$direct" ] || printf 'direct_links = %s\n' "$direct"
  [ -z "$tokens" ] || printf 'tokens = %s\n' "$tokens"
  [ -z "$gossip" ] || printf 'gossip = "%s"\n' "$gossip"
  [ "$standby" != no-copy ] || printf 'cache_dir = "cache"\n'
  printf '[ssh]\nuser = "root"\noptions = ["-o", "ConnectTimeout=10", "-o", "ServerAliveInterval=5"]\n'
  if [ "$compositor" = ds ]; then
    printf '[[node]]\nname = "ds"\nroles = ["data-server", "compositor"]\nhost = "%s"\nport = %d\n' "$("$testlan" addr "$lan" h1)" "$base"
  else
    printf '[[node]]\nname = "ds"\nroles = ["data-server"]\nhost = "%s"\nport = %d\n' "$("$testlan" addr "$lan" h1)" "$base"
    printf '[[node]]\nname = "comp"\nroles = ["compositor"]\nhost = "h2"\nport = %d\n' "$base"
  fi
  [ "$standby" = no ] || printf '[[node]]\nname = "ds-2"\nroles = ["data-server"]\nhost = "h3"\nport = %d\n' "$base"
  [ "$standby" != no-copy ] || printf 'mesh = "%s"\n' "$dir/no-copy/$mesh"
  for k in $(seq "$first_agent" "$hosts"); do
    printf '[[node]]\nname = "agent-%d"\nroles = ["agent"]\nhost = "h%d"\nport = %d\n' $((k - first_agent + 1)) "$k" "$base"
  done
} >"$dir/cluster.toml"

logs=$dir/logs
on_launcher() { ip netns exec "$lan-$launch_host" "$@"; } # the launcher's host: h1, or its own
date +%s%N >"$dir/started_ns" # wall clock at launch: time to first frame (bench/lan)
on_launcher env ECOVE="$ecove" ECOVE_LOG_DIR="$logs" "$root/deploy/cluster.sh" "$dir/cluster.toml" --out "$dir/out" >"$dir/cluster.out" 2>&1 &
cluster=$!
chaos() { on_launcher env ECOVE_TESTLAN="$lan" "$root/deploy/chaos.sh" "$logs" "$@"; }
if ! chaos wait-ready $((startup + 60)) >/dev/null; then
  wait "$cluster" || true
  cat "$dir/cluster.out" >&2
  echo "$me: FAIL: the ring did not become ready (logs in $logs)" >&2
  exit 1
fi
read -r -a ring <<<"$(grep -m1 'cluster ready' "$logs/ds.log" | sed 's/.*ring order //; s/,//g')"
victim=${ring[1]:-${ring[0]}}
sleep 1.5
hold=${ECOVE_LAN_FAULT_S:-2}
case "$fault" in
  none) ;;
  kill) chaos kill "$victim" ;;
  kill-ds) chaos kill ds ;;
  freeze) chaos freeze "$victim"; sleep "$hold"; chaos resume "$victim" ;;
  link-down) chaos link-down "$victim"; sleep "$hold"; chaos link-up "$victim" ;;
  partition) chaos partition "$victim"; sleep "$hold"; chaos heal "$victim" ;;
  join)
    new=h$((hosts + 1))
    addr=$("$testlan" addr "$lan" "$new")
    seed=$("$testlan" addr "$lan" "h$first_agent"):$base
    echo "join agent-new $new $(date +%s%N) seed $seed"
    on_launcher ssh "$new" "$(printf '%q ' "$ecove" node --config "$dir/cluster.toml" --join "$seed" --id agent-new --listen "$addr:$base")" \
      >>"$logs/agent-new.log" 2>&1 </dev/null &
    ;;
esac >>"$dir/actions.txt"
rc=0
wait "$cluster" || rc=$?
cat "$dir/cluster.out"
[ $rc -eq 0 ] || { echo "$me: FAIL: the cluster exited with $rc (logs in $logs)" >&2; exit 1; }
# Every frame, in order, pixel-exact, not blank (zoomed to fit at 160x120, the bunny covers
# 3,067-4,424 of 19,200 pixels over 24 views and the dragon 2,278-4,279), no holes.
if [ "$masks" != exact ]; then
  # The same config in one process, no network (on the launcher's host, where h1.. resolve): the LAN may not
  # change a single byte.
  on_launcher "$ecove" cluster --config "$dir/cluster.toml" --out "$dir/one" >"$dir/one.out" 2>&1 || { cat "$dir/one.out" >&2; die "the one-process run failed"; }
  differ=0
  for f in "$dir"/one/frame_*.png; do cmp -s "$f" "$dir/out/$(basename "$f")" || differ=$((differ + 1)); done
  n=$(ls "$dir"/one/frame_*.png | wc -l)
  [ "$n" -eq "$frames" ] && [ "$differ" -eq 0 ] || { echo "$me: FAIL: $differ of $n frames differ from the one-process run" >&2; exit 1; }
  echo "$me: $frames frames byte-identical to the one-process run ($masks masks)"
fi
python3 - "$dir/out/stats.json" "$frames" "$masks" "$fault" "$((hosts - first_agent + 1))" <<'EOF'
import json, sys
stats = json.load(open(sys.argv[1]))
frames = int(sys.argv[2])
exact = sys.argv[3] == "exact"
fault, agents = sys.argv[4], int(sys.argv[5])
got = stats["frames"]
bad = []
if len(got) != frames:
    bad.append(f"{len(got)} frames written, expected {frames}")
for i, f in enumerate(got):
    if f["frame"] != i: bad.append(f"frame {i} is numbered {f['frame']}")
    if exact and f["mismatched_pixels"] != 0: bad.append(f"frame {i}: {f['mismatched_pixels']} pixels differ from the reference")
    if f["covered_pixels"] <= 1500: bad.append(f"frame {i}: only {f['covered_pixels']} pixels covered")
if exact and stats["summary"]["holes"] != 0: bad.append(f"{stats['summary']['holes']} holes")
lost = [e.get("agent") for e in stats.get("membership_events", []) if e.get("event") == "lost"]
joined = [e.get("agent") for e in stats.get("membership_events", []) if e.get("event") == "joined"]
takeovers = [e for e in stats.get("membership_events", []) if e.get("event") == "data_server_lost"]
if fault == "kill-ds":
    if len(takeovers) != 1 or takeovers[0].get("by") != "ds-2": bad.append(f"takeovers: {takeovers}, expected one by ds-2")
    if lost: bad.append(f"lost: {lost}, expected nobody")
if fault == "join":
    if joined != ["agent-new"]: bad.append(f"joined: {joined or 'nobody'}, expected agent-new")
    if lost: bad.append(f"lost: {lost}, expected nobody")
    if stats.get("agents") != agents + 1: bad.append(f"{stats.get('agents')} agents at the end, expected {agents + 1}")
if bad:
    print("deploy/lan-scenario.sh: FAIL: " + "; ".join(bad[:10]), file=sys.stderr)
    sys.exit(1)
print(f"deploy/lan-scenario.sh: {frames} frames exact; agents at the end {stats.get('agents')}; lost: {', '.join(lost) or 'none'}; joined: {', '.join(joined) or 'none'}")
EOF
