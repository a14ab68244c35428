#!/usr/bin/env bash
# Installs every Debian package mlsr needs to build, test and draw figures
# (python3-h5py: the tests' h5py-written corpus of damaged files; libssl-dev: the SHA-256
# of the HDF5 files' seal).
# (libopenmpi-dev, openmpi-bin: the optional distributed synthesis, docs/distributed.md).
# (python3-dev, python3-numpy, pybind11-dev, python3-pybind11, python3-pytest: the Python
# package and its tests, docs/python.md).
# A no-op (no apt-get at all) when they are all present. Needs root or sudo.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libeigen3-dev
  libboost-random-dev libboost-math-dev libboost-iostreams-dev
  libboost-system-dev libboost-filesystem-dev
  libhdf5-dev
  libssl-dev
  libgtest-dev
  libcli11-dev libtomlplusplus-dev nlohmann-json3-dev
  libgnuplot-iostream-dev gnuplot-nox
  libsdp-dev libblas-dev liblapack-dev
  libopenmpi-dev openmpi-bin
  time
  python3-h5py
  python3-dev python3-numpy pybind11-dev python3-pybind11 python3-pytest
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
