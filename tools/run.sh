#!/usr/bin/env bash
# Set up (if needed), configure, build, then the main job: design the paper's
# three controllers for the shipped default config, certify them, and run the
# paper's Monte Carlo test on each exported table.
set -euo pipefail
cd "$(dirname "$0")/.."
config="${1:-grids/ranger-paper.yaml}"
out="${2:-results}"
bash tools/setup.sh
cmake --preset default > /dev/null
cmake --build --preset default
echo
echo "== ipwalk design $config --out $out"
./build/ipwalk design "$config" --out "$out"
for table in "$out"/*.csv; do
  echo
  echo "== ipwalk simulate $config $table"
  ./build/ipwalk simulate "$config" "$table" --runs 1000 --steps 1000 --seed 1
done
