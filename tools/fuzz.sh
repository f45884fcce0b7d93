#!/usr/bin/env bash
# Builds the libFuzzer harnesses of ipwalk's readers (YAML config, CSV, JSON,
# .mat; tests/fuzz/) with clang++ -fsanitize=fuzzer,address,undefined into
# build-fuzz/, and runs each for its share of SECONDS (default 60 in all),
# starting from the seed corpus of the shipped files. Exits 1 on any finding
# (the crashing input is kept in build-fuzz/artifacts/).
#   tools/fuzz.sh 60        # about a minute in all (part of tools/test.sh)
#   tools/fuzz.sh 3600      # a long run: an hour in all
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
out=build-fuzz
cxx=${CXX_FUZZ:-clang++}
if ! command -v "$cxx" >/dev/null; then echo "fuzz: $cxx not found (Debian: clang, libclang-rt-14-dev)"; exit 1; fi
mkdir -p "$out/obj" "$out/artifacts" "$out/generated/include/ipwalk"
# The version header CMake generates, made here from the same template.
version=$(sed -n 's/^project(ipwalk VERSION \([0-9.]*\).*/\1/p' CMakeLists.txt)
IFS=. read -r major minor patch <<< "$version"
sed -e "s/@PROJECT_VERSION@/$version/" -e "s/@PROJECT_VERSION_MAJOR@/$major/" -e "s/@PROJECT_VERSION_MINOR@/$minor/" \
    -e "s/@PROJECT_VERSION_PATCH@/$patch/" include/ipwalk/version.hpp.in > "$out/generated/include/ipwalk/version.hpp.new"
cmp -s "$out/generated/include/ipwalk/version.hpp.new" "$out/generated/include/ipwalk/version.hpp" ||
  mv "$out/generated/include/ipwalk/version.hpp.new" "$out/generated/include/ipwalk/version.hpp"
rm -f "$out/generated/include/ipwalk/version.hpp.new"

flags=(-std=c++20 -O1 -g -fno-omit-frame-pointer -fno-math-errno -ffp-contract=off -DNDEBUG
       -fsanitize=address,undefined -fno-sanitize-recover=undefined
       -Iinclude -I"$out/generated/include" $(pkg-config --cflags eigen3 matio))
libs=(-lyaml-cpp $(pkg-config --libs matio) -lz)
# src/io_mat.cpp loads matio by its soname (CMakeLists.txt reads it the same way).
matio_soname=$(objdump -p "$(pkg-config --variable=libdir matio)/libmatio.so" | awk '$1 == "SONAME" {print $2}')
[ -n "$matio_soname" ] || { echo "fuzz: cannot read matio's soname" >&2; exit 1; }
flags+=("-DIPWALK_MATIO_SONAME=\"$matio_soname\"")
sources=(src/model.cpp src/table.cpp src/io.cpp src/io_mat.cpp src/mat_elements.cpp src/advice.cpp)
harnesses=(config csv json mat)

# Rebuild an object when its source or any header is newer.
newest_header=$(ls -t include/ipwalk/*.hpp include/ipwalk/detail/*.hpp tests/fuzz/*.hpp | head -1)
objects=()
for src in "${sources[@]}"; do
  obj="$out/obj/$(basename "$src" .cpp).o"
  if [ ! -f "$obj" ] || [ "$src" -nt "$obj" ] || [ "$newest_header" -nt "$obj" ]; then
    echo "fuzz: compiling $src"
    "$cxx" "${flags[@]}" -fsanitize=fuzzer-no-link -c "$src" -o "$obj"
  fi
  objects+=("$obj")
done
for h in "${harnesses[@]}"; do
  bin="$out/fuzz_$h"
  if [ ! -f "$bin" ] || [ "tests/fuzz/fuzz_$h.cpp" -nt "$bin" ] || [ "$newest_header" -nt "$bin" ] ||
     [ -n "$(find "$out/obj" -newer "$bin" -name '*.o')" ]; then
    echo "fuzz: linking $bin"
    "$cxx" "${flags[@]}" -fsanitize=fuzzer "tests/fuzz/fuzz_$h.cpp" "${objects[@]}" "${libs[@]}" -o "$bin"
  fi
done

# Seed corpora: the shipped files, and the hand-made seeds in tests/fuzz/corpus.
seed() {
  local name=$1; shift
  mkdir -p "$out/corpus/$name"
  for f in "$@"; do [ -f "$f" ] && cp -n "$f" "$out/corpus/$name/" || true; done
}
seed config grids/*.yaml
seed csv grids/*.csv tests/fuzz/corpus/csv/*
seed json tests/fuzz/corpus/json/*
seed mat tests/fuzz/corpus/mat/* tests/fuzz/regressions/mat-*

share=$(( seconds / ${#harnesses[@]} )); [ "$share" -ge 1 ] || share=1
# A huge allocation that fails returns NULL, as in a normal build (matio then
# reports the file as unreadable), instead of ASan's out-of-memory abort.
export ASAN_OPTIONS=${ASAN_OPTIONS:-allocator_may_return_null=1}
status=0
for h in "${harnesses[@]}"; do
  log="$out/fuzz_$h.log"
  if ! "$out/fuzz_$h" -max_total_time="$share" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1000000 -max_len=65536 -print_final_stats=1 \
       -artifact_prefix="$out/artifacts/$h-" "$out/corpus/$h" >"$log" 2>&1; then
    echo "fuzz: $h FOUND A FAILURE (see $log and $out/artifacts/)"; grep -m5 -E "ERROR|runtime error|deadly|Timeout|leak" "$log" || true
    status=1
  fi
  runs=$(grep -m1 -oE 'stat::number_of_executed_units: +[0-9]+' "$log" | grep -oE '[0-9]+$' || echo 0)
  rate=$(grep -m1 -oE 'stat::average_exec_per_sec: +[0-9]+' "$log" | grep -oE '[0-9]+$' || echo 0)
  cov=$(grep -oE 'cov: [0-9]+ ft: [0-9]+' "$log" | tail -1 || true)
  echo "fuzz: $h: $runs inputs in ${share} s, $rate exec/s, ${cov:-no coverage line}, corpus $(ls "$out/corpus/$h" | wc -l) files"
done
exit $status
