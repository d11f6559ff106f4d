#!/usr/bin/env bash
# raycal's set-up and entry point on Debian 12 (run as root, or with sudo available).
#
#   ./dev.sh demo    install what is missing, build, run the main job on the bundled set
#   ./dev.sh test    install what is missing, build, run the whole test suite (and under ASan+UBSan);
#                    fails if a test skipped that is not labelled hardware; checks the formatting
#                    first and ends with a short run of every fuzz target
#   ./dev.sh build   install what is missing and build build/bin/raycal
#   ./dev.sh deps    only install the Debian packages
#   ./dev.sh format  lay out every C++ file as .clang-format says
#
# Every step is idempotent and quick when there is nothing to do.
set -euo pipefail
cd "$(dirname "$0")"

# Debian 12 packages: toolchain, the libraries raycal links, and what the tests use.
PACKAGES=(
  build-essential cmake ninja-build pkg-config ccache
  libopencv-dev libopencv-contrib-dev libeigen3-dev libceres-dev
  libsuitesparse-dev libaravis-dev libusb-1.0-0-dev aravis-tools libcamera-dev linux-libc-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev nlohmann-json3-dev libspdlog-dev
  python3-opencv python3-numpy python3-mrcal python3-yaml xvfb xauth xdotool imagemagick iproute2 util-linux
  # The format check (.clang-format) and the fuzz configuration's libFuzzer (fuzz/README.md).
  clang-format clang libclang-rt-14-dev
  # Real calibration images for the tests: opencv_stereo_chess (left*.jpg, right*.jpg) under
  # /usr/share/doc/opencv-doc/examples/data/.
  opencv-doc
  # The report's browser test (tools/report_command_test.cc): headless Chromium loads the page.
  chromium
)
JOBS=${JOBS:-$(nproc)}
# ccache hashes paths relative to the checkout, so clones in other folders (CI's) share the cache;
# without NOHASHDIR it would also hash the build folder into every object built with -g (the
# sanitizer build), and no clone would ever hit.
export CCACHE_BASEDIR=$PWD CCACHE_NOHASHDIR=true

as_root() { if [ "$(id -u)" = 0 ]; then "$@"; else sudo "$@"; fi; }

deps() {
  local missing=()
  for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "dev.sh: installing ${missing[*]}" >&2
    as_root apt-get update -q
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
  fi
}

# configure_and_build DIR [cmake options...]
configure_and_build() {
  local dir=$1; shift
  if [ ! -f "$dir/build.ninja" ]; then
    cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release "$@"
  fi
  cmake --build "$dir" -j "$JOBS"
}

build() { deps; configure_and_build build; }

# run_suite DIR [ctest options...]: ctest in DIR (one entry per gtest case), then the skip check:
# only cases labelled "hardware" may skip; any other skip fails, with the test and its reason.
run_suite() {
  local dir=$1; shift
  local report="$PWD/$dir/ctest-junit.xml" failed=0
  rm -f "$report"
  # Skipped cases' output is capped like failed ones' (--test-output-size-failed): whole in the
  # report, where the check reads the reason and looks for a failure after the skip.
  (cd "$dir" && ctest --output-on-failure -j "$JOBS" --test-output-size-failed 1048576 \
    --output-junit "$report" "$@") || failed=1
  python3 cmake/check_skips.py "$dir" "$report" || failed=1
  return "$failed"
}

# check_format: every tracked C++ file as the project's .clang-format lays it out (`./dev.sh format`
# rewrites them so).
check_format() {
  if ! command -v clang-format >/dev/null; then
    echo "dev.sh: clang-format is missing: ./dev.sh deps installs it" >&2
    return 1
  fi
  local bad=() file
  while IFS= read -r -d '' file; do
    clang-format --dry-run --Werror "$file" >/dev/null 2>&1 || bad+=("$file")
  done < <(git ls-files -z '*.cc' '*.h')
  if [ ${#bad[@]} -gt 0 ]; then
    echo "dev.sh: these files are not formatted as .clang-format says (run ./dev.sh format):" >&2
    printf '  %s\n' "${bad[@]}" >&2
    return 1
  fi
  echo "dev.sh: every C++ file is formatted as .clang-format says" >&2
}

run_tests() {
  deps
  check_format
  build
  run_suite build
  # The same suite under AddressSanitizer and UndefinedBehaviorSanitizer, but for the tests labelled
  # "slow" (long numeric runs whose memory behaviour the fast tests already exercise).
  configure_and_build build-asan -DRAYCAL_SANITIZE=ON -DRAYCAL_BUILD_BENCHMARKS=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo
  ASAN_OPTIONS=detect_leaks=1 run_suite build-asan -LE slow
  # A bounded run of every parser's fuzz target (fuzz/README.md; longer runs: fuzz/run.sh SECONDS).
  JOBS=$JOBS fuzz/run.sh "${RAYCAL_FUZZ_SECONDS:-20}"
}

demo() {
  build
  local out=out/demo
  rm -rf "$out"
  build/bin/raycal capture --source "replay:data/demo?fps=0" -o "$out" --headless
}

case "${1:-}" in
  deps) deps ;;
  build) build ;;
  test) run_tests ;;
  format) git ls-files -z '*.cc' '*.h' | xargs -0 clang-format -i ;;
  demo) demo ;;
  *) sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'; exit 2 ;;
esac
