#!/usr/bin/env bash
# Installs the Debian 12 packages ooc builds, tests and benchmarks with.
# Idempotent: does nothing (and needs no network) when everything is already installed.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config
  clang-14 libclang-rt-14-dev
  libopenmesh-dev libtbb-dev liblz4-dev
  pocl-opencl-icd ocl-icd-opencl-dev opencl-headers clinfo
  libosmesa6-dev libpng-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev nlohmann-json3-dev libcpp-httplib-dev libxxhash-dev robin-map-dev
)
# Reference tools for side-by-side benchmarks (not needed to build or test).
if [[ "${OOC_BENCH_DEPS:-0}" == 1 ]]; then
  packages+=(draco libdraco-dev libmeshoptimizer-dev wrk hyperfine time meshlab xvfb python3-matplotlib)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]} == 0)); then
  exit 0
fi

sudo=""
if [[ $(id -u) != 0 ]]; then
  command -v sudo >/dev/null || { echo "setup: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  sudo="sudo"
fi
echo "setup: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
