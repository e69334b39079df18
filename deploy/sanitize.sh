#!/usr/bin/env bash
# Builds ecove with AddressSanitizer + UndefinedBehaviorSanitizer in build-asan/ and runs the fast
# tests there (deploy/run-tests.sh runs this with ECOVE_SANITIZE=1). Leaks are suppressed only for
# the third-party libraries named in deploy/lsan.supp, UBSan findings only for the CAF header
# named in deploy/ubsan.supp.
# Sanitized processes run several times slower: the multi-process runtime tests get a CAF
# connection timeout of 3000 ms instead of 500 (ECOVE_TEST_CONNECTION_TIMEOUT, read by the tests'
# configs): at 500 ms the 4-process ring never formed under ASan (3 of 3 runs), though liveness
# should not depend on the build's speed (issue 14's round-trip-aware timeouts).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
jobs="$(nproc 2>/dev/null || echo 2)"
build="$root/build-asan"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DECOVE_SANITIZE=ON -DECOVE_BUILD_BENCH=OFF >/dev/null
echo "sanitize: building with ASan + UBSan in $build"
cmake --build "$build" -j "$jobs"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$root/deploy/ubsan.supp"
# use_tls=0: LSan's tracer crashed (signal 11) reading the thread-local storage of a process
# that had dlopen'ed Mesa's driver, every time `ecove render --masks exact` ran under the test
# binary (2026-12-18); without TLS roots only ld.so's own dlopen bookkeeping shows (lsan.supp).
export LSAN_OPTIONS="suppressions=$root/deploy/lsan.supp:print_suppressions=0:use_tls=0"
export ECOVE_TEST_CONNECTION_TIMEOUT=3000
cd "$build"
ctest --output-on-failure -j "$jobs" -E '^slow:'
