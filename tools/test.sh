#!/usr/bin/env bash
# Set up (if needed), configure, build and run every test with ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
cmake --preset default
cmake --build --preset default
ctest --preset default "$@"
