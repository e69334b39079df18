#!/usr/bin/env bash
# Plots the gossip simulator's JSON into three PNGs:
#   bench/gossip_sim/plot.sh docs/gossip_sim.json docs/
# -> gossip_convergence.png (join convergence in gossip rounds vs N, with a fitted c * log10 N),
#    gossip_detection.png (failure detection vs N, with the minimum suspicion timeout),
#    gossip_bytes.png (bytes per member per second vs N).
# Needs gnuplot and jq (installed here from Debian when missing).
set -euo pipefail
json="$1"; outdir="${2:-docs}"; outdir="${outdir%/}"
for tool in gnuplot:gnuplot-nox jq:jq; do
  command -v "${tool%%:*}" >/dev/null || { apt-get update -qq; DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${tool##*:}" >/dev/null; }
done
mkdir -p "$outdir"
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
profile="$(jq -r '.profile' "$json")"
probe_ms="$(jq -r '.options.probe_interval_ms' "$json")"
gossip_ms="$(jq -r '.options.gossip_interval_ms' "$json")"

# One file per loss rate: N, join rounds, first detection s, all-detected s, steady B/s, run B/s.
losses=$(jq -r '[.rows[].loss] | unique | .[]' "$json")
for l in $losses; do
  # Rows whose runs all collapsed (false deaths > 1%) keep only their traffic: their times mean nothing.
  jq -r --argjson l "$l" '.rows[] | select(.loss == $l) | select((.runs // 0) > 0) |
    (if .collapsed_runs == .runs then .join_gossip_rounds = null else . end) |
    "\(.nodes) \(.join_gossip_rounds // "NaN") \((.detect_first_ms // null) as $v | if $v == null then "NaN" else $v / 1000 end) \((.detect_all_ms // null) as $v | if $v == null then "NaN" else $v / 1000 end) \(.bytes_per_node_s_steady // "NaN") \(.bytes_per_node_s_run // "NaN")"' \
    "$json" > "$tmp/loss_$l.dat"
done
jq -r '.rows[] | select(.loss == 0) | "\(.nodes) \(.min_suspicion_ms / 1000)"' "$json" > "$tmp/min_suspicion.dat"

# c in rounds = c * log10 N, least squares through the origin on the loss-free runs.
c=$(awk '$2 != "NaN" { x = log($1) / log(10); sxy += x * $2; sxx += x * x } END { printf "%.3f", (sxx > 0 ? sxy / sxx : 0) }' "$tmp/loss_0.dat")

lines() { # $1: column, $2: extra style, $3: title suffix ("none": no key entry); one colour per loss rate
  local out=() l i=1 title
  for l in $losses; do
    if [ "${3:-}" = none ]; then title="notitle"; else title="title sprintf('loss %g%%${3:-}', $l * 100)"; fi
    out+=("'$tmp/loss_$l.dat' using 1:$1 with linespoints lw 2 pt 7 lc $i $2 $title")
    i=$((i + 1))
  done
  (IFS=,; echo "${out[*]}")
}

gnuplot <<GP
set terminal pngcairo size 1000,650 noenhanced font ",11"
set logscale x
set grid
set key top left
set xlabel 'members N'

set output '$outdir/gossip_convergence.png'
set title 'Join convergence: every member knows the newcomer ($profile profile, gossip round = $gossip_ms ms)'
set ylabel 'gossip rounds (1 probe period = $((probe_ms / gossip_ms)) rounds)'
set yrange [0:*]
plot $(lines 2 ""), $c * log10(x) with lines dt 2 lw 2 lc rgb 'black' title sprintf('%.2f * log10 N', $c)

set output '$outdir/gossip_detection.png'
set title 'Crash detection ($profile profile): all members hold it dead (solid), the first one does (dashed)'
set ylabel 'seconds after the crash'
plot $(lines 4 "" ": all members"), $(lines 3 "dt 2" none), '$tmp/min_suspicion.dat' using 1:2 with lines lw 2 lc rgb 'black' dt 3 title 'min suspicion timeout'

set output '$outdir/gossip_bytes.png'
set title 'Traffic per member ($profile profile), steady state before the join, incl. 28 B IPv4+UDP headers'
set ylabel 'bytes sent per member per second'
set logscale y
set yrange [*:*]
plot $(lines 5 "")
GP
echo "wrote $outdir/gossip_convergence.png $outdir/gossip_detection.png $outdir/gossip_bytes.png (c = $c)"
