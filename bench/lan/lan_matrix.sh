#!/usr/bin/env bash
# Frame interval and time to first frame over a matrix of LAN links (issue 14): each cell is one
# deploy/lan-scenario.sh run (a fresh test LAN of H hosts: data server + compositor on h1, an
# agent on each other host, started over ssh; the config's defaults but for the mesh, 160x120 and
# the frame count), the same shaping on every host (delay and loss each way, rate on egress).
# The first row is the unshaped LAN (veths on a bridge, 0.03 ms round trip), the baseline the
# ratios are taken against. Prints a table, writes OUT/lan_matrix.json and OUT/lan_matrix.png.
#
#   bench/lan/lan_matrix.sh OUT [--hosts H] [--mesh M] [--frames N] [--delays "0 5 20 50"]
#                           [--losses "0 1"] [--rates "1000 100"] [--args "--tokens 8 --window 8"]
#
# --args: more deploy/lan-scenario.sh options for every cell (the baseline row too).
#
# Time to first frame: from cluster.sh's launch to the first frame written (both this machine's
# wall clock), so it includes every node's start, the overlay join, scene distribution and the
# first frame. Frame interval: stats.json's median. Bytes through h1: the data server's sealed
# links, in + out over the whole run (scene distribution, relayed tokens and turns, sub-images:
# the compositor is on h1 too), per frame written. Needs root and deploy/install-deps.sh --testlan.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
me=bench/lan/lan_matrix.sh
[ $# -ge 1 ] || { echo "usage: $me OUT [--hosts H] [--mesh M] [--frames N] [--delays L] [--losses L] [--rates L]" >&2; exit 2; }
out=$1
shift
hosts=5 mesh=bunny.ply frames=60 delays="0 5 20 50" losses="0 1" rates="1000 100" extra=""
while [ $# -gt 0 ]; do
  [ $# -ge 2 ] || { echo "$me: $1 needs a value" >&2; exit 2; }
  case "$1" in
    --hosts) hosts=$2 ;;
    --mesh) mesh=$2 ;;
    --frames) frames=$2 ;;
    --delays) delays=$2 ;;
    --losses) losses=$2 ;;
    --rates) rates=$2 ;;
    --args) extra=$2 ;;
    *) echo "$me: unknown option $1" >&2; exit 2 ;;
  esac
  shift 2
done
mkdir -p "$out"
out=$(cd "$out" && pwd)
rows=$out/rows.jsonl
: >"$rows"

# cell LABEL DELAY LOSS RATE [shaping options...]
cell() {
  local label=$1 delay=$2 loss=$3 rate=$4
  shift 4
  local dir=$out/$label rc=0
  echo "$me: $label ..." >&2
  # shellcheck disable=SC2086 # --args is a list of options
  timeout 900 "$root/deploy/lan-scenario.sh" "$dir" --hosts "$hosts" --mesh "$mesh" --masks complement --frames "$frames" $extra "$@" \
    >"$dir.log" 2>&1 || rc=$?
  python3 - "$dir" "$label" "$delay" "$loss" "$rate" "$rc" >>"$rows" <<'EOF'
import json, os, re, sys
d, label, delay, loss, rate, rc = sys.argv[1:]
row = {"cell": label, "delay_ms": float(delay), "loss_pct": float(loss), "rate_mbit": float(rate), "ok": rc == "0"}
try:
    s = json.load(open(os.path.join(d, "out", "stats.json")))
    started = int(open(os.path.join(d, "started_ns")).read())
    row["frames"] = len(s["frames"])
    row["frame_interval_ms"] = s["summary"]["median_ms"]["frame_interval"]
    w = [f["written_wall_ns"] for f in s["frames"]]
    # The mean too: with several tokens in flight frames are written in bursts, and the median
    # gap then says little about throughput.
    row["frame_interval_mean_ms"] = (w[-1] - w[0]) / (len(w) - 1) * 1e-6 if len(w) > 1 else None
    row["first_frame_s"] = (s["frames"][0]["written_wall_ns"] - started) * 1e-9 if s["frames"] else None
    row["lost"] = [e.get("agent") for e in s.get("membership_events", []) if e.get("event") == "lost"]
    m = re.findall(r"sealed links: .*?; (\d+) bytes in, (\d+) out\)", open(os.path.join(d, "logs", "ds.log")).read())
    if m and s["frames"]:
        row["ds_bytes_per_frame"] = (int(m[-1][0]) + int(m[-1][1])) / len(s["frames"])
except Exception as e:  # a failed cell is a row too, with what went wrong
    row["error"] = str(e)
print(json.dumps(row))
EOF
}

cell base 0 0 0
for d in $delays; do
  for l in $losses; do
    for r in $rates; do
      opts=(--rate "$r")
      [ "$d" = 0 ] || opts+=(--delay "$d")
      [ "$l" = 0 ] || opts+=(--loss "$l")
      cell "d${d}_l${l}_r${r}" "$d" "$l" "$r" "${opts[@]}"
    done
  done
done

python3 - "$rows" "$out/lan_matrix.json" "$hosts" "$mesh" "$frames" "$extra" <<'EOF'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
base = rows[0].get("frame_interval_ms")
for r in rows:
    if base and r.get("frame_interval_ms"): r["interval_vs_base"] = r["frame_interval_ms"] / base
    if rows[0].get("frame_interval_mean_ms") and r.get("frame_interval_mean_ms"):
        r["mean_vs_base"] = r["frame_interval_mean_ms"] / rows[0]["frame_interval_mean_ms"]
json.dump({"hosts": int(sys.argv[3]), "mesh": sys.argv[4], "frames": int(sys.argv[5]), "args": sys.argv[6], "cells": rows},
          open(sys.argv[2], "w"), indent=1)
print(f"{'cell':<16} {'ok':>3} {'frames':>6} {'interval ms':>11} {'mean ms':>7} {'x base':>7} {'mean x':>6} {'first frame s':>13} {'KB via h1/frame':>15}  lost")
for r in rows:
    f = lambda k, fmt: (fmt % r[k]) if r.get(k) is not None else "-"
    print(f"{r['cell']:<16} {'yes' if r['ok'] else 'NO':>3} {f('frames', '%d'):>6} {f('frame_interval_ms', '%.1f'):>11} {f('frame_interval_mean_ms', '%.1f'):>7} "
          f"{f('interval_vs_base', '%.2f'):>7} {f('mean_vs_base', '%.2f'):>6} {f('first_frame_s', '%.1f'):>13} "
          f"{(('%.0f' % (r['ds_bytes_per_frame'] / 1024)) if r.get('ds_bytes_per_frame') else '-'):>15}  {','.join(r.get('lost') or []) or r.get('error', '')}")
EOF

# Plot: frame interval and time to first frame against the one-way delay, one line per loss x rate.
source "$root/bench/plot_tools.sh"
for l in $losses; do
  for r in $rates; do
    jq -r --argjson l "$l" --argjson r "$r" \
      '.cells[] | select(.cell != "base" and .loss_pct == $l and .rate_mbit == $r and .ok) | "\(.delay_ms) \(.frame_interval_ms) \(.first_frame_s)"' \
      "$out/lan_matrix.json" >"$out/series_l${l}_r${r}.dat"
  done
done
{
  echo "set terminal pngcairo size 1100,450 font ',10'"
  echo "set output '$out/lan_matrix.png'"
  echo "set multiplot layout 1,2 title 'ecove on a test LAN: $hosts hosts, $mesh, $frames frames (median frame interval; launch to first frame)'"
  echo "set xlabel 'one-way delay (ms)'; set grid; set key top left"
  base=$(jq '.cells[0].frame_interval_ms' "$out/lan_matrix.json")
  echo "set ylabel 'frame interval (ms)'"
  printf "plot %s title 'unshaped LAN' with lines dt 2 lc rgb 'black'" "$base"
  for l in $losses; do for r in $rates; do printf ", '%s' using 1:2 with linespoints title 'loss %s%%, %s Mbit/s'" "$out/series_l${l}_r${r}.dat" "$l" "$r"; done; done
  echo
  echo "set ylabel 'time to first frame (s)'"
  first=1
  for l in $losses; do for r in $rates; do
    [ $first = 1 ] && printf "plot " || printf ", "
    first=0
    printf "'%s' using 1:3 with linespoints title 'loss %s%%, %s Mbit/s'" "$out/series_l${l}_r${r}.dat" "$l" "$r"
  done; done
  echo
  echo "unset multiplot"
} | gnuplot
echo "$me: wrote $out/lan_matrix.json and $out/lan_matrix.png"
