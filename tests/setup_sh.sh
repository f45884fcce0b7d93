#!/usr/bin/env bash
# setup_sh.sh SOURCE_DIR: tools/setup.sh with fake dpkg-query, apt-get, apt-cache
# and clang on PATH (nothing is installed): IPWALK_SKIP_SETUP=1 runs none of
# them; otherwise the clang runtime package asked for is the one of the clang
# found (16 here), and of the clang apt would install when there is none.
set -euo pipefail
script="$1/tools/setup.sh"
fake="$(mktemp -d)"
trap 'rm -rf "$fake"' EXIT
mkdir "$fake/bin"
log="$fake/log"
# dpkg-query: everything is installed except libclang-rt-*-dev; apt-get logs its arguments.
cat > "$fake/bin/dpkg-query" <<'SH'
#!/bin/sh
for last; do :; done
case "$last" in libclang-rt-*) exit 1 ;; *) echo "install ok installed" ;; esac
SH
printf '#!/bin/sh\necho "apt-get $*" >> %s\n' "$log" > "$fake/bin/apt-get"
printf '#!/bin/sh\necho "clang\n  Depends: clang-17"\n' > "$fake/bin/apt-cache"
printf '#!/bin/sh\necho "Debian clang version 16.0.6 (15)"\n' > "$fake/bin/clang"
printf '#!/bin/sh\necho 1000\n' > "$fake/bin/id"   # not root: through sudo
printf '#!/bin/sh\n"$@"\n' > "$fake/bin/sudo"
chmod +x "$fake/bin/"*
base="$fake/bin:/usr/bin:/bin"

IPWALK_SKIP_SETUP=1 PATH="$base" bash "$script" | grep -q "setup: skipped (IPWALK_SKIP_SETUP=1)"
test ! -e "$log" || { echo "IPWALK_SKIP_SETUP=1 ran apt-get: $(cat "$log")"; exit 1; }

PATH="$base" bash "$script" > /dev/null
grep -q "apt-get install .* libclang-rt-16-dev$" "$log" || { echo "clang 16: $(cat "$log")"; exit 1; }
grep -q "libclang-rt-14-dev" "$log" && { echo "asked for the pinned 14: $(cat "$log")"; exit 1; }

rm "$fake/bin/clang" "$log"
# Without clang on PATH (a fake /usr/bin/clang would still be found: hide it with an empty PATH part first).
mkdir "$fake/noclang"
for tool in bash sh sed grep head cat echo mktemp rm; do ln -s "$(command -v $tool)" "$fake/noclang/$tool"; done
PATH="$fake/bin:$fake/noclang" bash "$script" > /dev/null
grep -q "apt-get install .* libclang-rt-17-dev$" "$log" || { echo "no clang (apt's 17): $(cat "$log")"; exit 1; }
echo "setup.sh: passed"
