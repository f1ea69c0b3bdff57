#!/usr/bin/env bash
# Fuzzes SABiom's readers: builds the libFuzzer targets of fuzz/ (clang, ASan + UBSan) in their own
# build folder, seeds each corpus with the project's own valid files, and runs every target for
# SECONDS (default 60), two at a time. SECONDS 0: each target runs its corpus once and stops.
#   scripts/fuzz.sh [SECONDS] [TARGET...]      targets: obj ply gltf landmarks rig expression
#                                              view_script protobuf pc2 png photo (default: all)
# Environment: SABIOM_FUZZ_BUILD (build folder, default build-fuzz: a fuzz-only folder, or a clang
# sanitizer build of the project, whose fuzz targets are used), SABIOM_FUZZ_JOBS (targets at
# a time, default 2), SABIOM_FUZZ_RSS_MB (memory limit per input, default 2048).
# Kept between runs: the corpora in BUILD/corpus/TARGET. What the fuzzers find (crashes, leaks,
# timeouts, inputs over the memory limit) goes to BUILD/findings/TARGET/, and the script exits 1.
# The regression inputs of tests/data/fuzz/TARGET/ are run at every start (libFuzzer runs every
# input of its corpus folders before it mutates). Each target's log is BUILD/logs/TARGET.log; the
# last lines printed are one summary line per target (time, executions, corpus size).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SECONDS_PER_TARGET="${1:-60}"
shift || true
ALL=(obj ply gltf landmarks rig expression view_script protobuf pc2 png photo)
TARGETS=("$@")
[ "${#TARGETS[@]}" -eq 0 ] && TARGETS=("${ALL[@]}")
BUILD="${SABIOM_FUZZ_BUILD:-$ROOT/build-fuzz}"
JOBS="${SABIOM_FUZZ_JOBS:-2}"
RSS_MB="${SABIOM_FUZZ_RSS_MB:-2048}"
CLANG="${SABIOM_FUZZ_CXX:-clang++-14}"
FACE_DIR="${SABIOM_FACE_MESH_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/sabiom/npm/node_modules/@mediapipe/face_mesh}"
export SABIOM_FACE_MESH_DIR="$FACE_DIR"

log() { printf '[fuzz %s] %s\n' "$(date +%H:%M:%S)" "$*"; }

for t in "${TARGETS[@]}"; do
  [[ " ${ALL[*]} " == *" $t "* ]] || { echo "fuzz.sh: unknown target '$t' (known: ${ALL[*]})" >&2; exit 2; }
done
[[ "$SECONDS_PER_TARGET" =~ ^[0-9]+$ ]] || { echo "fuzz.sh: SECONDS '$SECONDS_PER_TARGET' is not a whole number" >&2; exit 2; }

if grep -qs '^SABIOM_FUZZ_TARGETS:BOOL=ON' "$BUILD/CMakeCache.txt"; then
  # A clang sanitizer build of the whole project: its own fuzz targets.
  log "building the fuzz targets of $BUILD"
  cmake --build "$BUILD" -j "$JOBS" --target sabiom_fuzz_all
else
  # Line tables only: file:line in the reports at a third of the compile time of full debug info.
  cmake -S "$ROOT" -B "$BUILD" -G Ninja -DSABIOM_FUZZ=ON -DCMAKE_CXX_COMPILER="$CLANG" \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" >/dev/null
  cmake --build "$BUILD" -j "$JOBS"
fi

# Seeds: the default face's files as the project writes them, the data folder, the committed
# hand-written seeds of fuzz/seeds, and the canonical face's protobuf out of the npm package.
SEEDS="$BUILD/seeds"
rm -rf "$SEEDS"
mkdir -p "$SEEDS"
ASAN_OPTIONS=detect_leaks=0 "$BUILD/fuzz/make_seeds" "$SEEDS"
"$BUILD/fuzz/make_photo_seeds" "$SEEDS"
cp "$SEEDS"/png/*.png "$SEEDS/photo/"
for t in "${ALL[@]}"; do
  mkdir -p "$SEEDS/$t"
  if [ -d "$ROOT/fuzz/seeds/$t" ]; then cp "$ROOT/fuzz/seeds/$t"/* "$SEEDS/$t/"; fi
done
cp "$ROOT"/data/rig/*.json "$SEEDS/rig/"
cp "$ROOT"/data/expressions/*.json "$SEEDS/expression/"
cp "$ROOT"/tests/data/ict-facekit/landmarks68.json "$SEEDS/landmarks/"
python3 - "$FACE_DIR" "$SEEDS/protobuf/canonical.binarypb" <<'EOF'
import re, sys
pkg, out = sys.argv[1], sys.argv[2]
js = open(pkg + "/face_mesh_solution_packed_assets_loader.js").read()
m = re.search(r'"filename":\s*"[^"]*geometry_pipeline_metadata_landmarks\.binarypb",\s*"start":\s*(\d+),\s*"end":\s*(\d+)', js)
data = open(pkg + "/face_mesh_solution_packed_assets.data", "rb").read()
open(out, "wb").write(data[int(m.group(1)):int(m.group(2))])
EOF

run_target() {
  local t="$1"
  local corpus="$BUILD/corpus/$t" findings="$BUILD/findings/$t" regressions="$ROOT/tests/data/fuzz/$t"
  mkdir -p "$corpus" "$findings" "$BUILD/logs"
  local dirs=("$corpus" "$SEEDS/$t")
  [ -d "$regressions" ] && dirs+=("$regressions")
  local status=0 limit=(-max_total_time="$SECONDS_PER_TARGET")
  [ "$SECONDS_PER_TARGET" -eq 0 ] && limit=(-runs=0)
  # detect_leaks: a reader that leaks on an error path is a finding too (but for the third-party
  # leaks of fuzz/lsan.supp).
  ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=1 UBSAN_OPTIONS=print_stacktrace=1 \
    LSAN_OPTIONS="suppressions=$ROOT/fuzz/lsan.supp:print_suppressions=0" \
    "$BUILD/fuzz/fuzz_$t" "${limit[@]}" -timeout=20 \
    -rss_limit_mb="$RSS_MB" -malloc_limit_mb="$RSS_MB" -dict="$ROOT/fuzz/dict/$t.dict" \
    -artifact_prefix="$findings/" -print_final_stats=1 "${dirs[@]}" >"$BUILD/logs/$t.log" 2>&1 ||
    status=$?
  local execs files cov
  execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$BUILD/logs/$t.log" | tail -1)"
  cov="$(grep -o 'cov: [0-9]*' "$BUILD/logs/$t.log" | tail -1 | cut -d' ' -f2)"
  files="$(find "$corpus" -type f | wc -l)"
  if [ "$status" -ne 0 ] || [ -n "$(ls -A "$findings")" ]; then
    printf 'FINDING %-12s %ss, %s executions, corpus %s files; see %s and %s\n' "$t" \
      "$SECONDS_PER_TARGET" "${execs:-?}" "$files" "$findings" "$BUILD/logs/$t.log"
    grep -v -e '^#[0-9]' -e '^INFO:' "$BUILD/logs/$t.log" | tail -n 40 | sed "s/^/  $t| /"
    return 1
  fi
  printf 'ok      %-12s %ss, %s executions, coverage %s edges, corpus %s files (%s)\n' "$t" \
    "$SECONDS_PER_TARGET" "${execs:-?}" "${cov:-?}" "$files" "$(du -sh "$corpus" | cut -f1)"
}

log "fuzzing ${TARGETS[*]}: ${SECONDS_PER_TARGET} s each, $JOBS at a time"
mkdir -p "$BUILD/logs"
rm -f "$BUILD"/logs/*.failed
for t in "${TARGETS[@]}"; do
  while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do wait -n || true; done
  (run_target "$t" || touch "$BUILD/logs/$t.failed") &
done
wait
if compgen -G "$BUILD/logs/*.failed" >/dev/null; then
  log "findings in $BUILD/findings (each a file libFuzzer can rerun: $BUILD/fuzz/fuzz_TARGET FILE)"
  exit 1
fi
log "no findings"
