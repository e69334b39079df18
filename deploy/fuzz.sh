#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz, clang-14 with ASan + UBSan) in build-fuzz/ and runs
# each of them: once over tests/fuzz/regressions/<target>/ (every crash found so far), then for
# FUZZ_SECONDS (default 20) on a copy of tests/fuzz/corpus/<target>/ (the checked-in corpus is
# never written). One line per target; exits 1 when any target crashed, leaked, timed out or ran
# out of memory, naming the input that did it.
#
#   deploy/fuzz.sh [TARGET...]   e.g. deploy/fuzz.sh mesh_ply sealed_open (default: all)
#
# Environment: FUZZ_SECONDS (20) per target; FUZZ_BUILD (build-fuzz) the build folder;
# FUZZ_BUILD_JOBS (nproc) compile jobs; FUZZ_ARGS extra libFuzzer flags (e.g. "-jobs=4").
# Run outputs (corpus copies, crash inputs, logs) go to $FUZZ_BUILD/fuzz-runs/<time>/<target>/.
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${FUZZ_BUILD:-$root/build-fuzz}"
seconds="${FUZZ_SECONDS:-20}"
jobs="${FUZZ_BUILD_JOBS:-$(nproc 2>/dev/null || echo 2)}"
all_targets=(mesh_ply mesh_obj mesh_off mesh_stl mesh_ply_gz partition_file cluster_config wire_blocks gossip_decode sealed_open
             active_pixels)
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=("${all_targets[@]}")
for t in "${targets[@]}"; do
  [[ " ${all_targets[*]} " == *" $t "* ]] || { echo "deploy/fuzz.sh: unknown target '$t' (${all_targets[*]})" >&2; exit 2; }
done
case "$seconds" in '' | *[!0-9]*) echo "deploy/fuzz.sh: FUZZ_SECONDS must be a whole number of seconds" >&2; exit 2 ;; esac

set -e
"$root/deploy/install-deps.sh"
# clang-14 and the libFuzzer runtime: a tiny fuzzer must link.
probe_dir="$(mktemp -d)"
trap 'rm -rf "$probe_dir"' EXIT
links_fuzzer() {
  command -v clang++-14 >/dev/null 2>&1 || return 1
  printf '#include <cstddef>\n#include <cstdint>\nextern "C" int LLVMFuzzerTestOneInput(const std::uint8_t*, std::size_t) { return 0; }\n' \
    >"$probe_dir/probe.cpp"
  clang++-14 -fsanitize=fuzzer,address,undefined "$probe_dir/probe.cpp" -o "$probe_dir/probe" >/dev/null 2>&1
}
if ! links_fuzzer; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  echo "deploy/fuzz.sh: installing clang-14 libfuzzer-14-dev libclang-rt-14-dev"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends clang-14 libfuzzer-14-dev \
    libclang-rt-14-dev >/dev/null
  links_fuzzer || { echo "deploy/fuzz.sh: clang++-14 still cannot link -fsanitize=fuzzer" >&2; exit 1; }
fi

# Only the libraries and the fuzzers are built (target ecove_fuzz): not the app, tests or benchmarks.
if ! grep -q '^ECOVE_FUZZ:BOOL=ON' "$build/CMakeCache.txt" 2>/dev/null; then
  CC=clang-14 CXX=clang++-14 cmake -S "$root" -B "$build" -DECOVE_FUZZ=ON -DECOVE_BUILD_TESTS=OFF -DECOVE_BUILD_BENCH=OFF \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
fi
build_start=$SECONDS
cmake --build "$build" --target ecove_fuzz -j "$jobs" >"$build/fuzz-build.log" 2>&1 ||
  { tail -40 "$build/fuzz-build.log"; echo "deploy/fuzz.sh: build failed (log: $build/fuzz-build.log)" >&2; exit 1; }
echo "deploy/fuzz.sh: built the fuzz targets in $((SECONDS - build_start)) s ($build)"
set +e

runs="$build/fuzz-runs/$(date +%Y%m%d-%H%M%S)"
mkdir -p "$runs"
echo "deploy/fuzz.sh: ${#targets[@]} targets, ${seconds} s each; outputs in $runs"
failed=0
# Common flags: a 10 s input is a hang, 2 GB is a memory blow-up; both are findings.
flags=(-timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=2048 -print_final_stats=1)
for t in "${targets[@]}"; do
  bin="$build/tests/fuzz/fuzz_$t"
  dir="$runs/$t"
  mkdir -p "$dir/corpus" "$dir/artifacts"
  verdict=""

  # 1. Every regression input once.
  reg="$root/tests/fuzz/regressions/$t"
  nreg=0
  if [ -d "$reg" ]; then
    mapfile -t inputs < <(find "$reg" -type f ! -name '*.md' ! -name '.*' | sort)
    nreg=${#inputs[@]}
    if [ "$nreg" -gt 0 ]; then
      for input in "${inputs[@]}"; do
        if ! "$bin" "${flags[@]}" -artifact_prefix="$dir/artifacts/" "$input" >>"$dir/regressions.log" 2>&1; then
          verdict="CRASH on regression input $input (log: $dir/regressions.log)"
          break
        fi
      done
    fi
  fi

  # 2. Fuzzing on a copy of the corpus.
  if [ -z "$verdict" ]; then
    [ -d "$root/tests/fuzz/corpus/$t" ] && cp -r "$root/tests/fuzz/corpus/$t/." "$dir/corpus/"
    seeds=$(find "$dir/corpus" -type f | wc -l)
    # shellcheck disable=SC2086
    timeout -k 10 $((seconds + 120)) "$bin" "${flags[@]}" -max_total_time="$seconds" -artifact_prefix="$dir/artifacts/" \
      ${FUZZ_ARGS:-} "$dir/corpus" >"$dir/fuzz.log" 2>&1
    rc=$?
    artifact=$(find "$dir/artifacts" -type f | sort | head -1)
    if [ $rc -ne 0 ] || [ -n "$artifact" ]; then
      what=$(grep -m1 -oE 'ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer): .*|runtime error: .*|FUZZ_CHECK failed: .*|uncaught exception.*' \
        "$dir/fuzz.log" | cut -c1-160)
      [ $rc -eq 124 ] && what="${what:-hung past the time limit}"
      verdict="CRASH (${what:-exit $rc}), input: ${artifact:-none written} (log: $dir/fuzz.log)"
    else
      stats=$(grep -E '^#[0-9]+[[:space:]]+DONE' "$dir/fuzz.log" | tail -1)
      execs=$(grep -oE 'stat::number_of_executed_units: [0-9]+' "$dir/fuzz.log" | grep -oE '[0-9]+$')
      cov=$(sed -nE 's/.* cov: ([0-9]+) .*/\1/p' <<<"$stats")
      corp=$(sed -nE 's/.* corp: ([0-9]+)\/.*/\1/p' <<<"$stats")
      verdict="ok: ${execs:-?} runs in ${seconds} s, cov ${cov:-?}, corpus ${seeds} -> ${corp:-?} inputs"
    fi
  fi
  if [[ "$verdict" == CRASH* ]]; then
    failed=1
  elif [ "$nreg" -gt 0 ]; then
    verdict="$verdict; $nreg regression inputs pass"
  fi
  printf '%-15s %s\n' "$t" "$verdict"
done
if [ $failed -ne 0 ]; then
  echo "deploy/fuzz.sh: FAILED (crashing inputs above; save each under tests/fuzz/regressions/<target>/)"
  exit 1
fi
echo "deploy/fuzz.sh: all ${#targets[@]} targets passed"
