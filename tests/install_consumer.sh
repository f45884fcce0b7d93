#!/usr/bin/env bash
# Installs the built ipwalk into a temporary prefix, then builds and runs a
# consumer with find_package(ipwalk) and another with pkg-config.
set -euo pipefail
build="$1"
src="$2"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" > /dev/null
cmake -S "$src/tests/consumer" -B "$tmp/build" -DCMAKE_PREFIX_PATH="$tmp/prefix" -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$tmp/build" > /dev/null
"$tmp/build/consumer" "$src/grids/ranger-paper.yaml"
pc="$(find "$tmp/prefix" -name ipwalk.pc -printf '%h')"
flags="$(PKG_CONFIG_PATH="$pc" pkg-config --cflags --libs ipwalk)"
echo "pkg-config --cflags --libs ipwalk: $flags"
# shellcheck disable=SC2086
c++ -O1 -o "$tmp/consumer_pc" "$src/tests/consumer/main.cpp" $(PKG_CONFIG_PATH="$pc" pkg-config --cflags ipwalk) \
  $(PKG_CONFIG_PATH="$pc" pkg-config --libs ipwalk)
"$tmp/consumer_pc" "$src/grids/ranger-paper.yaml"
# The Python module (where it is built) goes under the prefix too, not into
# the system's site-packages.
if [ -d "$build/python/ipwalk" ]; then
  ls "$tmp/prefix/lib/python3/dist-packages/ipwalk/__init__.py" "$tmp/prefix/lib/python3/dist-packages/ipwalk/"_ipwalk*.so
fi
test -x "$tmp/prefix/bin/ipwalk"
"$tmp/prefix/bin/ipwalk" --version
