#!/bin/sh
# Builds the fuzz configuration and runs every fuzz target for SECONDS each (default 60) on its
# checked-in corpus (fuzz/corpus/TARGET/). Exits non-zero at the first crash, sanitizer report or
# hang; the input is left as crash-* or timeout-* in the work folder (default build-fuzz/runs).
#   fuzz/run.sh [SECONDS] [TARGET...]        e.g. fuzz/run.sh 600 model corners_vnl
# Environment: BUILD_DIR (default build-fuzz), JOBS (default 1), SEED (default 1).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
seconds=${1:-60}
[ $# -gt 0 ] && shift
targets=${*:-"session_json corners_vnl model corrections board_spec image_folder"}
build=${BUILD_DIR:-$root/build-fuzz}

export CCACHE_BASEDIR="$root" CCACHE_NOHASHDIR=true
if [ ! -f "$build/build.ninja" ]; then
  # clang brings libFuzzer (Debian: clang, libclang-rt-14-dev); without it, GCC and fuzz/driver.cc.
  compilers=""
  if command -v clang++ >/dev/null 2>&1; then
    compilers="-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++"
  fi
  # shellcheck disable=SC2086
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRAYCAL_FUZZ=ON \
    -DRAYCAL_BUILD_BENCHMARKS=OFF $compilers >/dev/null
fi
set --
for target in $targets; do set -- "$@" "fuzz_$target"; done
cmake --build "$build" -j"${JOBS:-1}" --target "$@"

# Any allocation above 2 GiB is a finding (a parser must not trust a size it reads), as is a leak.
export ASAN_OPTIONS="max_allocation_size_mb=2048:allocator_may_return_null=0:detect_leaks=1:abort_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
runs="$build/runs"
mkdir -p "$runs"
cd "$runs"
engine=$(cat "$build/fuzz/engine")
for target in $targets; do
  echo "== fuzz_$target ($engine): $seconds s"
  if [ "$engine" = libfuzzer ]; then
    # New inputs go to a work corpus; the checked-in one is only read.
    mkdir -p "corpus_$target"
    "$build/bin/fuzz_$target" -max_total_time="$seconds" -seed="${SEED:-1}" -timeout=10 \
      -rss_limit_mb=2048 -malloc_limit_mb=2048 "corpus_$target" "$here/corpus/$target"
  else
    "$build/bin/fuzz_$target" --seconds "$seconds" --seed "${SEED:-1}" --timeout 10 \
      "$here/corpus/$target"
  fi
done
