#!/usr/bin/env bash
# Sets up everything (Debian packages), builds skein and runs the whole test suite twice:
# an optimized build (AVX2 where the CPU has it, as scripts/reproduce.sh builds), then an
# AddressSanitizer + UndefinedBehaviorSanitizer build (the portable x86-64 default); then
# fuzzes the scenario reader for a minute (scripts/fuzz.sh), the log readers for half a
# minute (SKEIN_FUZZ_TARGET=log scripts/fuzz.sh) and skein serve's message parser for half a minute
# (SKEIN_FUZZ_TARGET=protocol scripts/fuzz.sh).
# Exits non-zero on any failure. Usage: bash scripts/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
jobs=$(nproc)

echo "== release build: build/" >&2
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DSKEIN_WERROR=ON -DSKEIN_AVX2="$(bash scripts/avx2.sh)" >/dev/null
cmake --build build -j"$jobs"
ctest --test-dir build --output-on-failure -j"$jobs"

echo "== sanitizer build (ASan + UBSan): build-asan/" >&2
# No Python bindings here: an uninstrumented interpreter cannot load an ASan-instrumented extension.
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSKEIN_SANITIZE=ON -DSKEIN_BUILD_BENCH=OFF -DSKEIN_BUILD_PYTHON=OFF \
      -DSKEIN_WERROR=ON >/dev/null
cmake --build build-asan -j"$jobs"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build-asan --output-on-failure -j"$jobs"

echo "== fuzzing the scenario reader (libFuzzer, ~60 s): build-fuzz/" >&2
bash scripts/fuzz.sh 60

echo "== fuzzing the log readers (libFuzzer, ~30 s): build-fuzz/" >&2
SKEIN_FUZZ_TARGET=log bash scripts/fuzz.sh 30

echo "== fuzzing skein serve's message parser (libFuzzer, ~30 s): build-fuzz/" >&2
SKEIN_FUZZ_TARGET=protocol bash scripts/fuzz.sh 30
