#!/usr/bin/env bash
# One deploy/lan-scenario.sh run, summed up in one line (issue 14's dragon and soak figures in
# docs/lan.md): exit status, frames written, launch to first frame, median frame interval, the
# overlay's suspicions and deaths in all logs (each suspicion either refuted or a death), agents
# lost, and the data server's planning times. With --ping, h2 pings h1 every 10 ms for the whole
# run: round trips (median, p99, max) and pings lost show the queue at h1's link.
#
#   bench/lan/scenario_summary.sh DIR [--ping] -- LAN-SCENARIO-ARGS...
#   bench/lan/scenario_summary.sh /tmp/d10 --ping -- --hosts 5 --mesh dragon.ply --masks complement --frames 24 --rate 10
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
me=bench/lan/scenario_summary.sh
[ $# -ge 2 ] || { echo "usage: $me DIR [--ping] -- LAN-SCENARIO-ARGS..." >&2; exit 2; }
dir=$1
shift
ping=0
while [ $# -gt 0 ] && [ "$1" != -- ]; do
  case "$1" in
    --ping) ping=1 ;;
    *) echo "$me: unknown option $1 (expected --ping or --)" >&2; exit 2 ;;
  esac
  shift
done
[ "${1:-}" = -- ] || { echo "$me: expected -- before the scenario's arguments" >&2; exit 2; }
shift
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
rm -f "$dir/ping.txt"
pinger=""
if [ $ping -eq 1 ]; then
  # lan-scenario names its LAN l<pid>; wait for its h2, then ping h1 from there until it goes.
  (
    for _ in $(seq 300); do
      ns=$(ip netns list | awk '{print $1}' | grep -E '^l[0-9]+-h2$' | head -n1 || true)
      [ -n "$ns" ] && break
      sleep 0.1
    done
    [ -n "$ns" ] && exec ip netns exec "$ns" ping -i 0.01 -D -W 1 10.77.0.11 >"$dir/ping.txt" 2>&1
  ) &
  pinger=$!
fi
start=$(date +%s%N)
rc=0
"$root/deploy/lan-scenario.sh" "$dir" "$@" >"$dir/scenario.out" 2>&1 || rc=$?
[ -z "$pinger" ] || { pkill -P "$pinger" 2>/dev/null || true; kill "$pinger" 2>/dev/null || true; wait "$pinger" 2>/dev/null || true; }
python3 - "$dir" "$start" "$rc" "$*" <<'PY'
import glob, json, re, sys
d, start, rc, args = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
sus = fail = 0
for f in glob.glob(d + "/logs/*.log"):
    t = open(f, errors="replace").read()
    sus += len(re.findall(r"gossip: \S+ suspected", t))
    fail += len(re.findall(r"gossip: \S+ failed", t))
try:
    plans = re.findall(r"planned in (\d+) ms, (?:mask proxies in \d+ ms, )?scene parts built in (\d+) ms", open(d + "/logs/ds.log", errors="replace").read())
except OSError:
    plans = []
line = f"{args}: exit {rc}"
try:
    s = json.load(open(d + "/out/stats.json"))
    w = [f["written_wall_ns"] for f in s["frames"]]
    lost = [e.get("agent") for e in s.get("membership_events", []) if e.get("event") == "lost"]
    line += f", {len(w)} frames"
    if w:
        line += f", first frame {(w[0] - start) * 1e-9:.1f} s, over {(w[-1] - w[0]) / 60e9:.1f} min"
    line += f", median interval {s['summary']['median_ms']['frame_interval']:.1f} ms, lost {', '.join(lost) or 'none'}"
except (OSError, ValueError, KeyError):
    line += ", no stats.json"
line += f", {sus} suspicions, {fail} deaths"
if plans:
    line += ", planned in " + " / ".join(f"{p} ms (parts {b} ms)" for p, b in plans)
try:
    rtts = []
    for l in open(d + "/ping.txt"):
        m = re.match(r"\[\d+\.\d+\].*icmp_seq=(\d+).*time=([\d.]+)", l)
        if m: rtts.append((int(m.group(1)), float(m.group(2))))
    if rtts:
        r = sorted(x[1] for x in rtts)
        line += (f"; ping h2 -> h1: median {r[len(r) // 2]:.2f} ms, p99 {r[int(len(r) * 0.99)]:.1f} ms, "
                 f"max {r[-1]:.1f} ms, {rtts[-1][0] - len(rtts)} of {rtts[-1][0]} lost")
except OSError:
    pass
print(line)
PY
exit "$rc"
