#!/usr/bin/env bash
# Installs what the tests need, builds, and runs the test suite with ctest.
# Tests tagged [slow] run too when ECOVE_SLOW=1 or under CI (CI=true), as a second ctest pass
# (the test-LAN scenarios last, one at a time).
# Under CI (or with ECOVE_FUZZ=1) every libFuzzer target then runs for a bounded time, seeded
# (deploy/fuzz.sh, build-fuzz/, about 9 minutes on 2 cores with its build); under CI (or with
# ECOVE_SANITIZE=1) the fast tests run again built with ASan + UBSan (deploy/sanitize.sh,
# build-asan/: about 35 minutes to build from scratch on 2 cores, 4 to test). ECOVE_FUZZ=0 or
# ECOVE_SANITIZE=0 skips a stage under CI. Every pass runs; the script exits 1 after the last when
# any failed, naming them.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
slow=0
{ [ "${ECOVE_SLOW:-0}" = "1" ] || [ "${CI:-}" = "true" ]; } && slow=1
# The [slow] test-LAN scenarios need the test LAN's packages (sshd, iptables, libnetfilter-queue),
# the live view's tests a browser (headless chromium, chromium-driver, python3-selenium).
if [ $slow -eq 1 ]; then "$root/deploy/install-deps.sh" --testlan --browser; else "$root/deploy/install-deps.sh"; fi
# Real meshes: ../shared/meshes when present (ECOVE_MESH_DIR overrides), else fetched.
if [ -z "${ECOVE_MESH_DIR:-}" ] && [ ! -d "$root/../shared/meshes" ]; then
  "$root/deploy/fetch-meshes.sh"
fi
"$root/deploy/build.sh"
cd "$root/build"
jobs="$(nproc 2>/dev/null || echo 2)"
# Every pass runs even when one before it failed, so that one failure does not hide the state of
# the others; the failed passes are named at the end and the script exits 1.
failed=()
pass() {  # NAME COMMAND...
  local name=$1; shift
  echo "== $name" >&2
  "$@" || failed+=("$name")
}
pass "fast tests" ctest --output-on-failure -j "$jobs" -E '^slow:'
if [ $slow -eq 1 ]; then
  pass "slow tests" ctest --output-on-failure -j "$jobs" -R '^slow:' -E '^slow:(test LAN|web:)'
  # The live view's browser tests, one at a time ("stuck" compares frame rates).
  pass "live view tests" ctest --output-on-failure -j 1 -R '^slow:web:'
  # One at a time: each builds a LAN of 4-5 namespaces with its own shaping, and their detection
  # bounds (under 1 s) assume the machine is not running another cluster beside them.
  pass "test LAN" ctest --output-on-failure -j 1 -R '^slow:test LAN'
fi
ci_default=0
[ "${CI:-}" = "true" ] && ci_default=1
if [ "${ECOVE_FUZZ:-$ci_default}" = "1" ]; then
  pass "fuzzing" env FUZZ_ARGS="${FUZZ_ARGS:--seed=1}" "$root/deploy/fuzz.sh"
fi
if [ "${ECOVE_SANITIZE:-$ci_default}" = "1" ]; then
  pass "ASan + UBSan" "$root/deploy/sanitize.sh"
fi
if [ ${#failed[@]} -gt 0 ]; then
  printf 'run-tests.sh: failed: %s\n' "$(IFS=,; echo "${failed[*]}" | sed 's/,/, /g')" >&2
  exit 1
fi
echo "run-tests.sh: every pass passed" >&2
