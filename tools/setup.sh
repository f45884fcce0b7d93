#!/usr/bin/env bash
# Installs the Debian packages ipwalk needs. Idempotent: installs only what is
# missing, so a second run does nothing. Works as root (no sudo) or via sudo.
# IPWALK_SKIP_SETUP=1 skips it all (the dependencies are already installed,
# or are managed otherwise).
set -euo pipefail

if [ "${IPWALK_SKIP_SETUP:-0}" = 1 ]; then
  echo "setup: skipped (IPWALK_SKIP_SETUP=1)"
  exit 0
fi

packages=(
  build-essential cmake pkg-config
  libeigen3-dev libsuitesparse-dev libceres-dev libboost-dev
  libgtest-dev libbenchmark-dev coinor-libipopt-dev
  libyaml-cpp-dev nlohmann-json3-dev libcli11-dev libmatio-dev
  libsleef-dev  # vectorised cos/sin (the simulator's AVX2 path)
  python3-dev pybind11-dev python3-numpy python3-matplotlib python3-pytest
  python3-venv python3-setuptools python3-wheel python3-pip  # pip install . (tests/python/pip_install.sh)
  help2man  # the man page build/ipwalk.1
  clang  # libFuzzer harnesses (tools/fuzz.sh); its runtime package is added below
)

if [ "$(id -u)" -eq 0 ]; then sudo_cmd=(); else sudo_cmd=(sudo); fi
export DEBIAN_FRONTEND=noninteractive
updated=no

installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

# Installs those of the given packages that are missing.
install_missing() {
  local missing=() pkg
  for pkg in "$@"; do installed "$pkg" || missing+=("$pkg"); done
  [ ${#missing[@]} -eq 0 ] && return 0
  echo "setup: installing ${missing[*]}"
  if [ "$updated" = no ]; then "${sudo_cmd[@]}" apt-get update -qq; updated=yes; fi
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

# The major version of the clang that `clang` is (Debian: clang depends on clang-N).
clang_major() {
  local major=""
  if command -v clang > /dev/null; then
    major="$(clang --version | sed -n 's/.*clang version \([0-9][0-9]*\).*/\1/p' | head -n 1)"
  fi
  if [ -z "$major" ]; then
    major="$(apt-cache depends clang 2>/dev/null | sed -n 's/^ *Depends: clang-\([0-9][0-9]*\)$/\1/p' | head -n 1)"
  fi
  echo "$major"
}

install_missing "${packages[@]}"
major="$(clang_major)"
if [ -z "$major" ]; then
  echo "setup: cannot tell the version of clang: install the libclang-rt-N-dev matching it for tools/fuzz.sh" >&2
else
  install_missing "libclang-rt-$major-dev"  # the sanitizer and libFuzzer runtime of that clang
fi
echo "setup: all $(( ${#packages[@]} + 1 )) packages present"
