#!/usr/bin/env bash
# run_sh_my_robot.sh SOURCE_DIR: the README's "bring your own robot" flow,
# `tools/run.sh my-robot.yaml out/`, on the example config of docs/config.md
# (speed_max 2.0 rad/s: the family's targets must come from the config), with
# the build as it is (no setup, no build).
set -euo pipefail
source="$1"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
python3 - "$source/docs/config.md" "$work/my-robot.yaml" <<'PY'
import sys
text = open(sys.argv[1]).read()
start = text.index("```yaml\n") + len("```yaml\n")
open(sys.argv[2], "w").write(text[start:text.index("```", start)])
PY
grep -q "speed_max: 2.0 " "$work/my-robot.yaml"
IPWALK_SKIP_SETUP=1 IPWALK_SKIP_BUILD=1 bash "$source/tools/run.sh" "$work/my-robot.yaml" "$work/out"
test -s "$work/out/family/family.json"
echo "run.sh my-robot.yaml: passed"
