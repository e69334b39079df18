#!/usr/bin/env bash
# Pixels that differ from the origin's frames against the offset, from `ecove extremes --json`
# (offsets on x alone and on x, y and z), log-log, one PNG.
#   bench/extremes/plot.sh docs/extremes/bunny_sweep.json docs/extremes/offsets.png
# Needs gnuplot and jq (installed from Debian when missing).
set -euo pipefail
json="$1"; png="$2"
source "$(dirname "$0")/../plot_tools.sh"
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
mesh=$(jq -r '.mesh | split("/") | last' "$json"); size=$(jq -r '"\(.width)x\(.height)"' "$json")
# offset, reference %, jigsaw %, codes changed (0 plotted at the floor of the log axis)
for kind in x xyz; do
  jq -r --arg k "$kind" '.rows[] | select(.variant | startswith($k + " + ")) |
    "\(.offset[0]) \(100 * .reference_wrong_pixels / .pixels_per_view) \(100 * .jigsaw_wrong_pixels / .pixels_per_view) \(.codes_changed)"' \
    "$json" > "$tmp/$kind.dat"
done
gnuplot <<GP
set terminal pngcairo size 900,560 noenhanced font ',10'
set output '$png'
set title '$mesh moved from the origin: pixels that differ from the origin frames (worst orbit view, $size)'
set logscale x; set logscale y; set grid
set xlabel 'offset (model units; the bunny is 0.15 across)'; set ylabel '% of pixels'
set yrange [0.0001:10]; set key top left
set label 'on the floor: identical frames' at graph 0.02, first 0.00017 tc rgb '#666666'
set arrow from graph 0, first 0.01 to graph 1, first 0.01 nohead dt 2 lc rgb '#888888'
set label 'target 0.01%' at graph 0.02, first 0.013 tc rgb '#666666'
f(v) = v > 0 ? v : 0.00012
plot '$tmp/x.dat' using 1:(f(\$2)) with linespoints lw 2 title 'reference, x offset', \
     '$tmp/xyz.dat' using 1:(f(\$2)) with linespoints lw 2 title 'reference, x y z offset', \
     '$tmp/x.dat' using 1:(f(\$3)) with linespoints dt 2 title 'jigsaw, x offset', \
     '$tmp/xyz.dat' using 1:(f(\$3)) with linespoints dt 2 title 'jigsaw, x y z offset'
GP
echo "wrote $png"
