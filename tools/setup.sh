#!/usr/bin/env bash
# Installs the Debian packages ipwalk needs. Idempotent: installs only what is
# missing, so a second run does nothing. Works as root (no sudo) or via sudo.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libeigen3-dev libsuitesparse-dev libceres-dev libboost-dev
  libgtest-dev libbenchmark-dev coinor-libipopt-dev
  libyaml-cpp-dev nlohmann-json3-dev libcli11-dev libmatio-dev
  libsleef-dev  # vectorised cos/sin (the simulator's AVX2 path)
  python3-dev pybind11-dev python3-numpy python3-matplotlib python3-pytest
  clang libclang-rt-14-dev  # libFuzzer harnesses (tools/fuzz.sh)
)

missing=()
for pkg in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$pkg")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi

if [ "$(id -u)" -eq 0 ]; then sudo_cmd=(); else sudo_cmd=(sudo); fi
echo "setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "setup: done"
