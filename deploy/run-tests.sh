#!/usr/bin/env bash
# Installs what the tests need, builds, and runs the test suite with ctest.
# Tests tagged [slow] run too when ECOVE_SLOW=1 or under CI (CI=true), as a second ctest pass.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/deploy/install-deps.sh"
# Real meshes: ../shared/meshes when present (ECOVE_MESH_DIR overrides), else fetched.
if [ -z "${ECOVE_MESH_DIR:-}" ] && [ ! -d "$root/../shared/meshes" ]; then
  "$root/deploy/fetch-meshes.sh"
fi
"$root/deploy/build.sh"
cd "$root/build"
jobs="$(nproc 2>/dev/null || echo 2)"
ctest --output-on-failure -j "$jobs" -E '^slow:'
if [ "${ECOVE_SLOW:-0}" = "1" ] || [ "${CI:-}" = "true" ]; then
  ctest --output-on-failure -j "$jobs" -R '^slow:'
fi
