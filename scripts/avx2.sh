#!/usr/bin/env bash
# Prints ON when this CPU runs x86-64-v3 code (AVX2, FMA, BMI2, …; the level SKEIN_AVX2 builds
# for), else OFF. glibc's dynamic loader reports the levels the CPU supports.
# Usage: cmake ... -DSKEIN_AVX2="$(bash scripts/avx2.sh)"
set -euo pipefail
if /lib64/ld-linux-x86-64.so.2 --help 2>/dev/null | grep -q 'x86-64-v3 (supported'; then
  echo ON
else
  echo OFF
fi
