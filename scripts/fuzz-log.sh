#!/usr/bin/env bash
# Fuzzes the log readers (io/measurement_log.h: fuzz/log_fuzz.cpp) with libFuzzer for SECONDS
# seconds (default 60), seeded from fuzz/log-seeds/ (a simulated log of
# tests/data/logs/hybrid-4.yaml and bad lines; copied into a temporary directory: nothing
# generated is kept in the tree). Builds fuzz/ with clang in build-fuzz/ as scripts/fuzz.sh
# does. Exits non-zero on any finding; the input is kept under build-fuzz/findings/.
# Usage: bash scripts/fuzz-log.sh [SECONDS] [extra libFuzzer flags]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
shift || true
jobs=$(nproc)

echo "== fuzz build (clang, libFuzzer + ASan + UBSan): build-fuzz/" >&2
cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
      -DSKEIN_BUILD_FUZZ=ON -DSKEIN_BUILD_TESTS=OFF -DSKEIN_BUILD_BENCH=OFF -DSKEIN_WERROR=ON >/dev/null
cmake --build build-fuzz -j"$jobs" --target skein_fuzz_log

corpus=$(mktemp -d)
trap 'rm -rf "$corpus"' EXIT
cp fuzz/log-seeds/* "$corpus"/
mkdir -p build-fuzz/findings
echo "== fuzzing the log readers for ${seconds} s (seeds: $(ls "$corpus" | wc -l) files)" >&2
UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ASAN_OPTIONS=detect_leaks=1 \
  build-fuzz/fuzz/skein_fuzz_log "$corpus" -max_total_time="$seconds" \
  -timeout=10 -rss_limit_mb=2048 -max_len=8192 -print_final_stats=1 \
  -artifact_prefix=build-fuzz/findings/ "$@"
