#!/usr/bin/env bash
# The command-line motion figures of docs/BENCHMARKS.md: one second of joy (levels 1 and 2) and
# of the kiss (level 1), half a second of joy at level 3, each with one and two threads, through
# `sabiom simulate --profile`; prints simulate_s and its stages from profile.json.
#   bench/simulate_figures.sh [SABIOM_BINARY [LEVELS]]   (default build/sabiom, "1 2 3")
# To compare two builds, run it for each in turn on a quiet machine (a shared VM's timings drift
# from hour to hour). Needs SABIOM_FACE_MESH_DIR (scripts/setup.sh sets it up) and python3.
set -euo pipefail
BIN="${1:-build/sabiom}"
LEVELS="${2:-1 2 3}"
OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT
run() {
  local label=$1
  shift
  "$BIN" simulate "$@" --profile --quiet --out "$OUT" >/dev/null
  python3 - "$label" "$OUT/profile.json" <<'PY'
import json, sys
p = json.load(open(sys.argv[2]))
s = p["stages"]
print("%-22s simulate %.3f s  solve %.3f  forces %.3f  factorization %.3f  setup %.3f  "
      "iterations %d  force evaluations %d  back-substitutions %d" % (
          sys.argv[1], p["simulate_s"], s["solve_s"], s["forces_s"], s["factorization_s"],
          p["setup_s"], p["newton_iterations"], p["force_evaluations"], p["back_substitutions"]))
PY
}
for level in $LEVELS; do
  duration=1
  [ "$level" -ge 3 ] && duration=0.5
  for threads in 1 2; do
    # A build without --threads runs on its one thread only.
    flag=(--threads "$threads")
    "$BIN" simulate --help | grep -q -- --threads || { [ "$threads" = 1 ] || continue; flag=(); }
    run "joy L$level ${threads}t" --expression joy --subdivide "$level" --duration "$duration" \
      --fps 60 "${flag[@]}"
    if [ "$level" = 1 ]; then
      run "kiss L$level ${threads}t" --expression kiss --subdivide "$level" --duration 1 --fps 60 \
        "${flag[@]}"
    fi
  done
done
