#!/usr/bin/env bash
# pip_install.sh PYTHON BUILD_DIR SOURCE_DIR VENV: `pip install .` of the
# source tree into a fresh venv (with the system's numpy, matplotlib and
# setuptools), reusing BUILD_DIR's configured build (IPWALK_CMAKE_BUILD_DIR: no
# second C++ build), then `import ipwalk` from outside the source tree. The
# Python tests then run against this installed package.
set -euo pipefail
python="$1" build="$2" source="$3" venv="$4"
rm -rf "$venv"
"$python" -m venv --system-site-packages "$venv"
IPWALK_CMAKE_BUILD_DIR="$build" "$venv/bin/pip" install --quiet --no-build-isolation --no-index "$source"
cd "$(mktemp -d)"
"$venv/bin/python" -c "import ipwalk, sys; print('ipwalk', ipwalk.__version__, 'from', ipwalk.__file__); sys.exit(not ipwalk.__file__.startswith('$venv/'))"
expected="$(sed -n 's/^project(ipwalk VERSION \([0-9.]*\).*/\1/p' "$source/CMakeLists.txt")"
"$venv/bin/python" -c "import ipwalk, sys; sys.exit(ipwalk.__version__ != '$expected')"
