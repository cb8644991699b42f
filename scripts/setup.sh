#!/usr/bin/env bash
# Installs every Debian package skein needs to build, test and plot. Run as root.
# Idempotent: packages already present are left alone.
set -euo pipefail
packages=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libyaml-cpp-dev libcli11-dev nlohmann-json3-dev libfmt-dev libsuitesparse-dev
  # An optimised single-threaded BLAS for CHOLMOD's supernodal factor (the alternatives system
  # prefers it to the reference BLAS / generic ATLAS; serial: the simulator runs trials in
  # parallel itself).
  libopenblas0-serial
  libgtest-dev libgmock-dev libbenchmark-dev
  # skein serve's transport (ZeroMQ) and the Python client's (examples/swarm_client.py).
  libzmq3-dev cppzmq-dev python3-zmq
  # The reader of skein serve's messages (a swarm's epoch is a megabyte of JSON).
  libsimdjson-dev
  # The scenario reader's fuzz target (scripts/fuzz.sh): clang and its libFuzzer runtime.
  clang libclang-rt-14-dev
  # The figures and the flight's film (matplotlib's Pillow writer; ffmpeg, when present, adds an mp4).
  python3 python3-matplotlib python3-numpy python3-pil
  # The Python bindings (python/, docs/python.md), their tests and benchmarks; Dask for sweeps.
  pybind11-dev python3-pybind11 python3-dev python3-pytest python3-pytest-benchmark python3-distributed
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
