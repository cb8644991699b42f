#!/usr/bin/env bash
# Fuzzes the scenario reader (parse_scenario) with libFuzzer for SECONDS seconds (default 60),
# seeded from the shipped scenarios and the bad-file corpus (copied into a temporary
# directory: nothing generated is kept in the tree). Builds fuzz/ with clang in build-fuzz/, or
# in SKEIN_FUZZ_BUILD when set: a build directory configured with clang and -DSKEIN_BUILD_FUZZ=ON
# whose fuzz targets the caller has built (scripts/test.sh passes its sanitizer build, and runs
# fuzzers side by side, which one build directory's ninja cannot).
# Each input must give a Scenario or an InputError, within 2 GB (-rss_limit_mb) and without
# hanging (-timeout). The format's limit is 10⁵ UAVs; the reader runs such a file in a few
# tenths of a second in the release build and a few seconds instrumented and sanitized, so
# the 10 s timeout catches a hang or an all-pairs check (which take hours at that size). Exits
# non-zero on any finding; the input that triggered it is kept under <build>/findings/.
# SKEIN_FUZZ_TARGET=protocol fuzzes skein serve's message parser instead (parse_message and the
# epoch conversion), seeded from fuzz/protocol-seeds/; SKEIN_FUZZ_TARGET=log the log readers
# (io/measurement_log.h), seeded from fuzz/log-seeds/ (a simulated log and bad lines).
# Usage: [SKEIN_FUZZ_TARGET=scenario|protocol|log] [SKEIN_FUZZ_BUILD=dir] bash scripts/fuzz.sh [SECONDS] [extra libFuzzer flags]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
shift || true
jobs=$(nproc)

build=${SKEIN_FUZZ_BUILD:-build-fuzz}
if [ -z "${SKEIN_FUZZ_BUILD:-}" ]; then
  echo "== fuzz build (clang, libFuzzer + ASan + UBSan): $build/" >&2
  cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
        -DSKEIN_BUILD_FUZZ=ON -DSKEIN_BUILD_TESTS=OFF -DSKEIN_BUILD_BENCH=OFF -DSKEIN_WERROR=ON >/dev/null
elif ! grep -q '^SKEIN_BUILD_FUZZ:BOOL=ON$' "$build/CMakeCache.txt" 2>/dev/null; then
  echo "fuzz.sh: SKEIN_FUZZ_BUILD=$build is not a build configured with -DSKEIN_BUILD_FUZZ=ON" >&2
  exit 2
fi
target=${SKEIN_FUZZ_TARGET:-scenario}
case "$target" in
  scenario) seeds=(scenarios/*.yaml tests/data/*.yaml tests/data/bad/*.yaml); max_len=4096 ;;
  protocol) seeds=(fuzz/protocol-seeds/*); max_len=65536 ;;
  log) seeds=(fuzz/log-seeds/*); max_len=8192 ;;
  *) echo "fuzz.sh: SKEIN_FUZZ_TARGET is scenario, protocol or log, not $target" >&2; exit 2 ;;
esac
dict=()
if [ -f "fuzz/$target.dict" ]; then dict=(-dict="fuzz/$target.dict"); fi
if [ -z "${SKEIN_FUZZ_BUILD:-}" ]; then
  cmake --build "$build" -j"$jobs" --target "skein_fuzz_$target"
elif [ ! -x "$build/fuzz/skein_fuzz_$target" ]; then
  echo "fuzz.sh: $build/fuzz/skein_fuzz_$target is not built" >&2
  exit 2
fi

corpus=$(mktemp -d)
trap 'rm -rf "$corpus"' EXIT
cp "${seeds[@]}" "$corpus"/
mkdir -p "$build/findings"
echo "== fuzzing $target for ${seconds} s (seeds: $(ls "$corpus" | wc -l) files)" >&2
UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ASAN_OPTIONS=detect_leaks=1 \
  "$build/fuzz/skein_fuzz_$target" "$corpus" "${dict[@]}" -max_total_time="$seconds" \
  -timeout=10 -rss_limit_mb=2048 -max_len="$max_len" -print_final_stats=1 \
  -artifact_prefix="$build/findings/" "$@"
