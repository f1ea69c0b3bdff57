#!/usr/bin/env bash
# SABiom set-up: installs every dependency (Debian packages, the default face from npm), builds,
# and then runs one of:
#   main     the main job on the default face (default)
#   test     every test (the normal build, then the ASan + UBSan build, then the readers' fuzz
#            targets for SABIOM_FUZZ_SECONDS (20) each, then clang-format)
#   install  only the dependencies and the face asset
#   build    dependencies, face asset and the build
# Safe to run again: installed packages and the cached face are kept.
set -euo pipefail

MODE="${1:-main}"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="${SABIOM_BUILD_DIR:-$ROOT/build}"
JOBS="${SABIOM_JOBS:-$(nproc)}"
FACE_PKG="@mediapipe/face_mesh"
FACE_VERSION="0.4.1657299874"
FACE_SHA256="c08a7e0742a326285da666cf81d77c8b6f3a181a2ee948cadaf166008e0d3bc7"
CACHE="${XDG_CACHE_HOME:-$HOME/.cache}/sabiom"
FACE_DIR="$CACHE/npm/node_modules/$FACE_PKG"
# The Khronos glTF validator (Apache-2.0), for the tests of `sabiom export`.
VALIDATOR_PKG="gltf-validator"
VALIDATOR_VERSION="2.0.0-dev.3.10"
VALIDATOR_SHA256="4e03dbdc3bc0d1342afd5d2d7ae341a7e3474502ccb872b02dbbaddaee0fdec6"
VALIDATOR_DIR="$CACHE/npm/node_modules/$VALIDATOR_PKG"
# three.js (MIT), for the test that opens the exports in a web page (GLTFLoader, AnimationMixer).
THREE_PKG="three"
THREE_VERSION="0.170.0"
THREE_SHA256="4a608a355dcaba72e0e5383cdc814303f5b6060b43c238cdf6932dceb699238d"
THREE_DIR="$CACHE/npm/node_modules/$THREE_PKG"

log() { printf '[setup %s] %s\n' "$(date +%H:%M:%S)" "$*"; }

PACKAGES=(build-essential cmake ninja-build pkg-config git ca-certificates
  libeigen3-dev libsuitesparse-dev libcli11-dev nlohmann-json3-dev libtinygltf-dev
  libgtest-dev libgmock-dev libbenchmark-dev clang-format
  libpng-dev libepoxy-dev libegl-dev libegl1 libgl1-mesa-dri
  libavcodec-dev libavformat-dev libavutil-dev libswscale-dev
  libdlib-dev libdlib-data libjpeg-dev libblas-dev liblapack-dev libopenblas0-serial
  libsqlite3-dev python3-skimage
  chromium fonts-dejavu-core blender
  pybind11-dev python3-pybind11 python3-dev python3-pytest python3-numpy python3-matplotlib
  libglfw3-dev libimgui-dev libgl1 libglx-mesa0 xvfb xauth
  clang-14 libclang-rt-14-dev libomp-14-dev ccache)

install_packages() {
  local missing=()
  # npm fetches the face asset; machines with their own Node.js keep it, others get Debian's.
  command -v npm >/dev/null 2>&1 || missing+=(nodejs npm)
  for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ "${#missing[@]}" -eq 0 ]; then
    log "Debian packages: all present"
    return
  fi
  log "installing Debian packages: ${missing[*]}"
  local SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

# install_npm_package WHAT PKG VERSION SHA256 DIR MARKER: fetches PKG@VERSION with `npm pack`,
# checks the tarball's SHA-256 and unpacks it into DIR (kept when DIR/MARKER exists and DIR is
# marked verified with that SHA-256).
install_npm_package() {
  local what="$1" pkg="$2" version="$3" sha="$4" dir="$5" marker="$6"
  if grep -qs "$sha" "$dir/.sabiom-verified" && [ -f "$dir/$marker" ]; then
    log "$what: $pkg@$version in $dir"
    return
  fi
  log "fetching $pkg@$version from the npm registry into $CACHE"
  local tmp tgz sum
  tmp="$(mktemp -d)"
  (cd "$tmp" && npm pack --silent "$pkg@$version" >/dev/null)
  tgz="$(ls "$tmp"/*.tgz)"
  sum="$(sha256sum "$tgz" | cut -d' ' -f1)"
  if [ "$sum" != "$sha" ]; then
    echo "setup: SHA-256 of $tgz is $sum, expected $sha: refusing to use it" >&2
    rm -rf "$tmp"
    exit 1
  fi
  rm -rf "$dir"
  mkdir -p "$dir"
  tar -xzf "$tgz" -C "$dir" --strip-components=1
  echo "$sha  $(basename "$tgz")" > "$dir/.sabiom-verified"
  rm -rf "$tmp"
  log "$what verified (SHA-256 $sha)"
}

install_face() {
  install_npm_package "default face" "$FACE_PKG" "$FACE_VERSION" "$FACE_SHA256" "$FACE_DIR" \
    face_mesh_solution_packed_assets.data
}

install_validator() {
  install_npm_package "glTF validator" "$VALIDATOR_PKG" "$VALIDATOR_VERSION" "$VALIDATOR_SHA256" \
    "$VALIDATOR_DIR" index.js
}

install_three() {
  install_npm_package "three.js" "$THREE_PKG" "$THREE_VERSION" "$THREE_SHA256" "$THREE_DIR" \
    build/three.module.js
}

build() {
  local dir="$1"
  shift
  # ccache (when installed): a rebuild, or another clone on the same machine (paths taken
  # relative to the clone), compiles nothing it has compiled before.
  local launcher=()
  command -v ccache >/dev/null 2>&1 && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  # The CI (CI=true) treats the project's warnings as errors.
  [ "${CI:-}" = true ] && launcher+=(-DSABIOM_WERROR=ON)
  export CCACHE_BASEDIR="$ROOT"
  cmake -S "$ROOT" -B "$dir" -G Ninja "${launcher[@]}" "$@" >/dev/null
  cmake --build "$dir" -j "$JOBS"
}

install_packages
install_face
export SABIOM_FACE_MESH_DIR="$FACE_DIR"
install_validator
export SABIOM_GLTF_VALIDATOR="$VALIDATOR_DIR"
install_three
export SABIOM_THREE_DIR="$THREE_DIR"

case "$MODE" in
  install) ;;
  build) build "$BUILD" -DCMAKE_BUILD_TYPE=Release ;;
  main)
    build "$BUILD" -DCMAKE_BUILD_TYPE=Release
    OUT="${SABIOM_OUT:-$ROOT/sabiom-out}"
    "$BUILD/sabiom" info
    "$BUILD/sabiom" tissue --out "$OUT/tissue"
    "$BUILD/sabiom" demo --out "$OUT/demo"
    log "results are in $OUT: open $OUT/demo/index.html"
    ;;
  test)
    build "$BUILD" -DCMAKE_BUILD_TYPE=Release
    # The Release tests and the sanitizer build at once: each leaves a core idle at its end (the
    # longest test, the last objects and links), which the other fills. The build's output goes
    # to its log, printed when it is done.
    log "tests (Release), and meanwhile the AddressSanitizer + UndefinedBehaviorSanitizer build"
    # clang: it compiles the sanitizers' checks far faster than GCC (docs/BENCHMARKS.md, CI), and
    # its libFuzzer (in libclang-rt-14-dev) builds the readers' fuzz targets in the same folder.
    # Line tables only: file:line in the reports at a fraction of full debug information's cost;
    # -O1 compiles faster than -O2 and the tests run about as fast (docs/BENCHMARKS.md, CI).
    # The clone's path mapped to "." in them: ccache hashes the build folder's absolute path into
    # any compilation with debug information unless it is mapped, so without it no other clone's
    # objects would ever be reused.
    build "$BUILD-asan" -DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DSABIOM_SANITIZE=ON -DSABIOM_BUILD_BENCH=OFF \
      -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only -DNDEBUG -fdebug-prefix-map=$ROOT=." \
      >"$BUILD-asan.log" 2>&1 &
    asan_build=$!
    release_tests=0
    (cd "$BUILD" && ctest --output-on-failure -j "$JOBS") || release_tests=$?
    asan_built=0
    wait "$asan_build" || asan_built=$?
    log "the sanitizer build's log ($BUILD-asan.log), last lines:"
    tail -n 5 "$BUILD-asan.log"
    [ "$release_tests" -eq 0 ] || { log "Release tests failed"; exit "$release_tests"; }
    [ "$asan_built" -eq 0 ] || { cat "$BUILD-asan.log"; log "the sanitizer build failed"; exit 1; }
    # The fuzz targets run while the sanitizer tests do: a target's run lasts its seconds however
    # much of the machine it gets, so beside the tests it costs them only its share, not its time
    # again. Its output goes to its log, printed when it is done.
    log "tests under AddressSanitizer + UndefinedBehaviorSanitizer (clang), and meanwhile the" \
      "fuzz targets (clang, ASan + UBSan): ${SABIOM_FUZZ_SECONDS:-20} s each"
    SABIOM_FUZZ_BUILD="$BUILD-asan" SABIOM_FUZZ_JOBS="$JOBS" \
      bash "$ROOT/scripts/fuzz.sh" "${SABIOM_FUZZ_SECONDS:-20}" >"$BUILD-fuzz.log" 2>&1 &
    fuzzing=$!
    # A failed test runs once more: LeakSanitizer's stop-the-world tracer can crash at a process's
    # exit ("Tracer caught signal 11", google/sanitizers#1353; tests/CMakeLists.txt removes the
    # known cause, llvmpipe's threads); a real finding fails twice.
    asan_tests=0
    (cd "$BUILD-asan" && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
      SABIOM_SANITIZER_BUILD=1 ctest --output-on-failure -j "$JOBS" --repeat until-pass:2) ||
      asan_tests=$?
    fuzzed=0
    wait "$fuzzing" || fuzzed=$?
    log "the fuzz targets' log ($BUILD-fuzz.log), last lines:"
    tail -n 12 "$BUILD-fuzz.log"
    [ "$asan_tests" -eq 0 ] || { log "tests under the sanitizers failed"; exit "$asan_tests"; }
    [ "$fuzzed" -eq 0 ] || { cat "$BUILD-fuzz.log"; log "the fuzz targets found something"; exit 1; }
    log "clang-format check"
    (cd "$ROOT" && git ls-files '*.cpp' '*.hpp' | xargs clang-format --dry-run -Werror)
    log "all checks passed"
    ;;
  *)
    echo "usage: scripts/setup.sh [main|test|install|build]" >&2
    exit 2
    ;;
esac
