#!/usr/bin/env bash
# One PNG per knob from bench/knobs/run.py's JSON: render time of the slowest node, sub-image
# bytes, memory held per node and pixels wrong, against the knob's value, one line per mesh.
#   bench/knobs/plot.sh docs/knobs.json docs/      # writes docs/knob_<name>.png
# Needs gnuplot and jq (installed from Debian when missing).
set -euo pipefail
json="$1"; dir="$2"
source "$(dirname "$0")/../plot_tools.sh"
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
agents=$(jq -r '.agents' "$json"); size=$(jq -r '"\(.width)x\(.height)"' "$json")
for knob in $(jq -r '[.runs[].knob] | unique | .[]' "$json"); do
  plots=(); meshes=$(jq -r --arg k "$knob" '[.runs[] | select(.knob == $k) | .mesh] | unique | .[]' "$json")
  for mesh in $meshes; do
    # index, value, render ms, KB, holds, wrong % (vs the whole mesh where measured)
    jq -r --arg k "$knob" --arg m "$mesh" '[.runs[] | select(.knob == $k and .mesh == $m)] | to_entries[] |
      "\(.key) \(.value.value) \(.value.render_ms) \(.value.bytes / 1000) \(.value.holds) \(100 * (.value.wrong_share_vs_unculled // .value.wrong_share))"' \
      "$json" > "$tmp/$knob-${mesh%.*}.dat"
  done
  gp="$tmp/$knob.gp"
  {
    echo "set terminal pngcairo size 1100,760 noenhanced font ',10'"
    echo "set output '$dir/knob_$knob.png'"
    echo "set multiplot layout 2,2 title 'knob: $knob ($agents agents, $size, one llvmpipe thread per node)'"
    echo "set grid; set key top left; set xlabel '$knob'; set yrange [0:*]"
    panel() {
      echo "set title '$1'; set ylabel '$2'"
      local line="plot"
      for mesh in $meshes; do
        line+=" '$tmp/$knob-${mesh%.*}.dat' using 1:$3:xticlabels(2) with linespoints lw 2 title '${mesh%.*}',"
      done
      echo "${line%,}"
    }
    panel "render, slowest node (draw + readback)" "ms" 3
    panel "sub-image bytes per frame (all nodes)" "KB" 4
    panel "memory per node: own + packed buddy + masks" "share of the whole mesh" 5
    panel "pixels wrong against the reference (mean per frame)" "% of the image" 6
    echo "unset multiplot"
  } > "$gp"
  gnuplot "$gp"
  echo "wrote $dir/knob_$knob.png"
done
