#!/usr/bin/env bash
# False positives under load: a loopback cluster of AGENTS agents renders for MINUTES while every
# core is kept busy by another process; no node is touched, so every "lost" the data server
# reports is a false positive. Prints one line: minutes, agents, frames written, false positives.
#
#   bench/failover/soak.sh [MINUTES=10] [AGENTS=8] [DIR=a fresh temporary folder]
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
minutes=${1:-10}
agents=${2:-8}
dir=${3:-$(mktemp -d -t ecove-soak.XXXXXX)}
mkdir -p "$dir"
base=$((20000 + ($$ % 600) * 20)) # below the ephemeral range (32768-60999)
{
  printf '[scene]\nmesh = "bunny.ply"\n[render]\nwidth = 320\nheight = 240\nframes = 1000000\n'
  printf '[output]\npng = false\nreference = false\n[runtime]\nrebalance = false\n'
  printf '[[node]]\nname = "ds"\nroles = ["data-server", "compositor"]\nport = %d\n' "$base"
  for a in $(seq "$agents"); do printf '[[node]]\nname = "agent-%d"\nroles = ["agent"]\nport = %d\n' "$a" $((base + a)); done
} >"$dir/cluster.toml"
load=()
cleanup() {
  for p in "${load[@]}"; do kill "$p" 2>/dev/null || true; done
  [ -n "${cluster:-}" ] && kill -TERM "$cluster" 2>/dev/null && wait "$cluster" 2>/dev/null || true
}
trap cleanup EXIT
for _ in $(seq "$(nproc)"); do (while :; do :; done) & load+=($!); done
ECOVE_LOG_DIR="$dir/logs" "$root/deploy/cluster.sh" "$dir/cluster.toml" --out "$dir/out" >"$dir/cluster.out" 2>&1 &
cluster=$!
"$root/deploy/chaos.sh" "$dir/logs" wait-ready 300 >/dev/null
sleep $((minutes * 60))
written=$(grep -c '^frame ' "$dir/logs/ds.log" || true)
last=$(grep '^frame ' "$dir/logs/ds.log" | tail -n1 | sed 's/frame \([0-9]*\).*/\1/' || true)
lost=$(grep -c ' lost (' "$dir/logs/ds.log" || true)
alive=$(kill -0 "$cluster" 2>/dev/null && echo yes || echo no)
echo "soak: $minutes min, $agents agents, $(nproc) busy loops: ${last:-0} frames written (progress lines $written), false positives $lost, cluster still running: $alive (logs in $dir)"
