#!/usr/bin/env bash
# Sets up everything (Debian packages), builds and installs skein (library, CLI, Python package
# into the default prefix /usr/local) and reproduces the paper's study into out/ (or the
# directory given as $1): CSVs, figures and report.md.
# Usage: bash scripts/reproduce.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# AVX2 where the CPU has it: the reference figures of the reproduction come from that build.
# The closed loop is chaotic, so the x86-64 baseline build (no FMA) prints other last digits
# of the closed-loop figures.
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DSKEIN_AVX2="$(bash scripts/avx2.sh)" >/dev/null
cmake --build build -j"$(nproc)" --target skein_cli skein_python
# The Python package into Debian's python3 (/usr/local/lib/python3.X/dist-packages): afterwards
# `python3 -c "import skein"` works from anywhere (docs/python.md).
cmake --install build >/dev/null
./build/skein reproduce --out "${1:-out}"
