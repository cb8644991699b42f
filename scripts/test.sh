#!/usr/bin/env bash
# Sets up everything (Debian packages), builds skein and runs the whole test suite
# (docs/testing.md):
#   1. the optimized build (GCC, AVX2 where the CPU has it, as scripts/reproduce.sh builds),
#      build/: every test, unit and statistical, and the Python package's;
#   2. the sanitizer build (clang, AddressSanitizer + UndefinedBehaviorSanitizer, with the
#      libFuzzer targets), build-asan/: every unit test and the statistical tests of
#      sanitized_statistical below;
#   3. the fuzzers of that build, seeded from the corpus: the scenario reader for a minute,
#      the log readers and skein serve's message parser for half a minute each.
# Exits non-zero on any failure. Usage: bash scripts/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
jobs=$(nproc)
SECONDS=0
stage() { echo "== [$(printf '%4d' "$SECONDS") s] $*" >&2; }

stage "optimized build: build/"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DSKEIN_WERROR=ON -DSKEIN_AVX2="$(bash scripts/avx2.sh)" >/dev/null
cmake --build build -j"$jobs"
stage "optimized build: every test"
ctest --test-dir build --output-on-failure -j"$jobs"

# The Monte Carlo tests that also run sanitized: one of each code path that the unit tests
# reach only in a smaller case — the score of every sensing law, sampling through the dense
# and the sparse factor, the snapshot ML on each law, the sparse filter and the sparse
# smoother's launch, the paper model's draw, the likelihood forms, the guarded policy and the
# reproduction's all-or-nothing output.
sanitized_statistical=(
  'Models/ScoreMonteCarlo\..*' 'CrlbNumericsMonteCarlo\..*' 'CrlbSparseMonteCarlo\..*'
  'SupernodalCholeskyMonteCarlo\..*' 'Localizer/LocalizerMonteCarlo\..*/circle_.*'
  'EkfSparseMonteCarlo\.TracksAsTheExactFilterDoesIn3d' 'SmootherSparseMonteCarlo\.ItsLaunchAtTheReckoning.*'
  'PaperModelMonteCarlo\.ErrorCovarianceIsTheBound' 'ResidualsMonteCarlo\..*' 'MeasurementMonteCarlo\..*'
  'SimulatorMonteCarlo\.GuardedPolicyNeverViolates.*' 'CliMonteCarlo\.ReproduceIsAllOrNothing'
)

# clang at -O1 with line tables only (OSS-Fuzz's flags): it compiles the sanitized build far
# faster than GCC at -O2 -g, and reports still name the file and line. Its fuzz targets serve
# stage 3. No Python bindings: an uninstrumented interpreter cannot load an instrumented extension.
stage "sanitizer build (clang, ASan + UBSan, libFuzzer targets): build-asan/"
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
      -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only -DNDEBUG" -DSKEIN_SANITIZE=ON -DSKEIN_BUILD_FUZZ=ON \
      -DSKEIN_BUILD_BENCH=OFF -DSKEIN_BUILD_PYTHON=OFF -DSKEIN_WERROR=ON >/dev/null
cmake --build build-asan -j"$jobs"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
stage "sanitizer build: every unit test"
ctest --test-dir build-asan --output-on-failure -j"$jobs" -L unit
stage "sanitizer build: the chosen statistical tests"
for pattern in "${sanitized_statistical[@]}"; do  # a renamed test must not drop out silently
  n=$(ctest --test-dir build-asan -N -L statistical -R "^${pattern}\$" | sed -n 's/^Total Tests: //p')
  ((${n:-0} > 0)) || { echo "test.sh: no statistical test matches ${pattern}" >&2; exit 1; }
done
ctest --test-dir build-asan --output-on-failure -j"$jobs" -L statistical \
      -R "^($(IFS='|'; echo "${sanitized_statistical[*]}"))\$"
unset ASAN_OPTIONS UBSAN_OPTIONS

# The three fuzzers on the two cores at once (the scenario reader's minute on one, the log
# readers' and the message parser's half minutes after each other on the other), each into its
# log; a finding prints the log and fails the suite.
stage "fuzzing: the scenario reader 60 s | the log readers 30 s, then skein serve's message parser 30 s"
export SKEIN_FUZZ_BUILD=build-asan
fuzz() {  # TARGET SECONDS
  if SKEIN_FUZZ_TARGET=$1 bash scripts/fuzz.sh "$2" >"build-asan/fuzz-$1.log" 2>&1; then
    echo "fuzz $1: clean, $(grep -o 'stat::number_of_executed_units: [0-9]*' "build-asan/fuzz-$1.log" | grep -o '[0-9]*$') runs" >&2
  else
    cat "build-asan/fuzz-$1.log" >&2
    echo "fuzz $1: FAILED (log above; the input is under build-asan/findings/)" >&2
    return 1
  fi
}
fuzz scenario 60 & scenario=$!
{ fuzz log 30 && fuzz protocol 30; } & others=$!
status=0
wait "$scenario" || status=1
wait "$others" || status=1
((status == 0)) || exit 1
stage "every stage passed"
