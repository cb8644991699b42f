#!/usr/bin/env bash
# Sets up everything (Debian packages), builds skein and reproduces the paper's study into
# out/ (or the directory given as $1): CSVs, figures and report.md.
# Usage: bash scripts/reproduce.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target skein_cli
./build/skein reproduce --out "${1:-out}"
