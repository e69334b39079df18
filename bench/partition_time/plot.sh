#!/usr/bin/env bash
# Plots partition time against Gaea-N from the benchmark's JSON:
#   bench/partition_time/plot.sh out/partition_time.json docs/partition_time.png
# Needs gnuplot and jq (installed here from Debian when missing).
set -euo pipefail
json="$1"; png="$2"
source "$(dirname "$0")/../plot_tools.sh"
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
for mesh in $(jq -r '[.[].mesh] | unique | .[]' "$json"); do
  jq -r --arg m "$mesh" '.[] | select(.mesh == $m) |
    "\(.schema) \(.total_ms) \(.brute_force_total_ms // "NaN") \(.thesis_ms // "NaN")"' "$json" > "$tmp/${mesh%.*}.dat"
done
plots=()
for dat in "$tmp"/*.dat; do
  name="$(basename "$dat" .dat)"
  plots+=("'$dat' using 1:2 with linespoints lw 2 title '$name: ecove (exact O(1))'")
  plots+=("'$dat' using 1:3 with linespoints dt 2 title '$name: brute force O(S)'")
  if awk '$4 != "NaN" { found = 1 } END { exit !found }' "$dat"; then
    plots+=("'$dat' using 1:4 with points pt 7 ps 1.5 title '$name: thesis Table 4.6'")
  fi
done
gnuplot <<GP
set terminal pngcairo size 1000,650 noenhanced font ",11"
set output '$png'
set title 'EMP partition time (classify + group, mesh in memory), one core'
set xlabel 'Gaea-N (6 N^2 code-vectors)'
set ylabel 'milliseconds'
set logscale xy
set grid
set key outside right
plot $(IFS=,; echo "${plots[*]}")
GP
echo "wrote $png"
