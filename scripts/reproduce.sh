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
# The python3 first on PATH may be another CPython than Debian's (a pyenv, say). When it loads the
# same extensions (same EXT_SUFFIX), it gets a copy of the installed package too; the numpy,
# matplotlib and Dask that the package's calls use are Debian's, so /usr/bin/python3 stays the
# interpreter to use.
built_for="$(sed -n 's/^Python3_EXECUTABLE:FILEPATH=//p' build/CMakeCache.txt)"
package_dir() { (cd / && "$1" -c 'import os, skein; print(os.path.dirname(skein.__file__))' 2>/dev/null); }
ext_suffix() { "$1" -c 'import sysconfig; print(sysconfig.get_config_var("EXT_SUFFIX"))'; }
installed="$(package_dir "$built_for")"
if command -v python3 >/dev/null && [ "$(package_dir python3)" != "$installed" ] &&
   [ "$(ext_suffix python3)" = "$(ext_suffix "$built_for")" ]; then
  site="$(python3 -c 'import sysconfig; print(sysconfig.get_path("platlib"))')"
  rm -rf "$site/skein" && cp -r "$installed" "$site/skein"
fi
./build/skein reproduce --out "${1:-out}"
