#!/usr/bin/env bash
# Installs quadjoule's build dependencies from Debian 12 packages. Idempotent: it runs apt-get only when
# a package is missing, so the README commands can call it every time at almost no cost.
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config
  libeigen3-dev coinor-libipopt-dev libpagmo-dev libopenmpi-dev openmpi-bin libyaml-cpp-dev libcli11-dev nlohmann-json3-dev libfmt-dev
  libgeographiclib-dev   # WGS84 <-> the mission's local frame (QGroundControl plans)
  libopenblas0-serial gnuplot-nox fonts-dejavu-core
  pybind11-dev python3-dev python3-numpy
  libgtest-dev libbenchmark-dev
  clang libclang-rt-14-dev   # scripts/fuzz.sh: libFuzzer and clang's sanitizer runtimes
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "quadjoule setup: installing ${missing[*]}" >&2
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null 2>&1 || { echo "quadjoule setup: need root or sudo to install ${missing[*]}" >&2; exit 1; }
  SUDO="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
