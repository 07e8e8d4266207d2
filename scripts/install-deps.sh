#!/usr/bin/env bash
# Installs the Debian 12 packages shakelab builds against (only those missing).
set -euo pipefail
pkgs=(build-essential cmake ninja-build pkg-config
      libopencv-dev libeigen3-dev libfftw3-dev libhdf5-dev zlib1g-dev
      libgtest-dev libbenchmark-dev libcli11-dev libtomlplusplus-dev
      libpng-dev libtiff-dev  # the light PNG and TIFF modules (libvision/media/png_module.cpp, tiff_module.cpp)
      hdf5-tools  # h5dump, which the bench/ and docs/ scripts read results with
      slurm-wlm munge  # the one-node cluster of the sweep tests (scripts/slurm-local.sh)
      clang)           # the libFuzzer targets (tests/fuzz, issue 15)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all packages present"
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
