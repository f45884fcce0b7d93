#!/usr/bin/env bash
# Set up (if needed), configure, build, then the main job: design the paper's
# three controllers for the shipped default config (the narrowest certified
# goal sets entered within 3 worst-case steps), certify them, verify each
# exported table again, run the paper's Monte Carlo test on it, and bracket
# how narrow any goal set can be (ipwalk limits); then a family of 16
# controllers with its proved switching matrix, re-proved: over the same
# fractions of the config's speed_max as 0.3-2.2 rad/s are of the paper's
# (0.117-0.860 speed_max; 0.3-2.2 rad/s for grids/ranger-paper.yaml).
# IPWALK_SKIP_SETUP=1: no package check (tools/setup.sh); IPWALK_SKIP_BUILD=1:
# use build/ as it is (no configure, no build).
set -euo pipefail
cd "$(dirname "$0")/.."
config="${1:-grids/ranger-paper.yaml}"
out="${2:-results}"
[ "$out" = / ] || out="${out%/}"  # out/ and out name one folder: no out//name in what is printed
bash tools/setup.sh
if [ "${IPWALK_SKIP_BUILD:-0}" != 1 ]; then
  cmake --preset default > /dev/null
  cmake --build --preset default
fi
echo
echo "== ipwalk design $config --out $out"
# The tables this design writes: those newer than this mark (the folder may
# hold tables of another config from earlier runs).
mark="$(mktemp)"
trap 'rm -f "$mark"' EXIT
./build/ipwalk design "$config" --out "$out"
mapfile -t tables < <(find "$out" -maxdepth 1 -name '*.csv' -newer "$mark" | sort)
if [ "${#tables[@]}" -eq 0 ]; then
  echo "run.sh: found no table that the design wrote to $out" >&2
  exit 1
fi
# Each controller's figures next to its table (ipwalk plot), where the Python
# module was built.
plots=no
designed=()
if ./build/ipwalk plot --help > /dev/null 2>&1; then plots=yes; fi
for table in "${tables[@]}"; do
  stem="${table%.csv}"
  echo
  echo "== ipwalk verify $config $stem.json   (an independent check of the exported table)"
  ./build/ipwalk verify "$config" "$stem.json" --seed 2
  echo
  echo "== ipwalk simulate $config $table"
  ./build/ipwalk simulate "$config" "$table" --runs 1000 --steps 1000 --seed 1
  if [ "$plots" = yes ]; then
    echo
    echo "== ipwalk plot returnmap|verdict|trajectories $config $stem.json --out $stem-KIND.png"
    for kind in returnmap verdict trajectories; do
      ./build/ipwalk plot "$kind" "$config" "$stem.json" --out "$stem-$kind.png"
    done
    designed+=("$stem.json")
  fi
done
if [ "$plots" = yes ]; then
  echo
  echo "== ipwalk plot tables $config ${designed[*]} --out $out/tables.png; ipwalk plot front $out/report.json"
  ./build/ipwalk plot tables "$config" "${designed[@]}" --out "$out/tables.png"
  ./build/ipwalk plot front "$out/report.json" --out "$out/front.png"
fi
echo
echo "== ipwalk limits $config --json $out/limits.json"
./build/ipwalk limits "$config" --json "$out/limits.json"
# The family's targets from the config's speed_max (as validated, in the limits report).
targets="$(python3 -c '
import json, sys
speed_max = json.load(open(sys.argv[1]))["config"]["limits"]["speed_max"]
paper = 2.5573423705088847  # grids/ranger-paper.yaml: the family over 0.3-2.2 rad/s
print("%.6g:%.6g:16" % (0.3 / paper * speed_max, 2.2 / paper * speed_max))' "$out/limits.json")"
echo
echo "== ipwalk family $config --targets $targets --out $out/family"
./build/ipwalk family "$config" --targets "$targets" --out "$out/family"
echo
echo "== ipwalk verify $config $out/family/family.json   (re-proves every member and every switching entry)"
./build/ipwalk verify "$config" "$out/family/family.json"
if [ "$plots" = yes ]; then
  echo
  echo "== ipwalk plot switching $out/family/family.json --out $out/family/switching.png"
  ./build/ipwalk plot switching "$out/family/family.json" --out "$out/family/switching.png"
fi
