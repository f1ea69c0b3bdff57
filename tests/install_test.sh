#!/usr/bin/env bash
# The installed package for a consumer outside the tree: installs BUILD into a fresh prefix,
# configures tests/install (find_package(sabiom)) against it with nothing of the source tree on
# its paths, builds the README's example (examples/basic.cpp), installs it into the prefix, runs
# it and checks that it read the installed rig; with PYTHON (the python of a build with the
# module), imports the installed module and checks that it reads the installed data too.
# Usage: install_test.sh SOURCE BUILD WORK [PYTHON]
set -euo pipefail
SRC="$1" BUILD="$2" WORK="$3" PYTHON="${4:-}"
rm -rf "$WORK"
mkdir -p "$WORK"
PREFIX="$WORK/prefix"
cmake --install "$BUILD" --prefix "$PREFIX" >"$WORK/install.log"
for f in include/sabiom/physics/simulator.hpp share/sabiom/rig/default.json \
  share/sabiom/expressions/joy.json lib/cmake/sabiom/sabiomConfig.cmake; do
  [ -f "$PREFIX/$f" ] || { echo "install_test: $PREFIX/$f was not installed" >&2; exit 1; }
done
launcher=()
command -v ccache >/dev/null 2>&1 && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S "$SRC/tests/install" -B "$WORK/build" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$PREFIX" -DCMAKE_INSTALL_PREFIX="$PREFIX" "${launcher[@]}" \
  -DEXAMPLE_SOURCE="$SRC/examples/basic.cpp" >"$WORK/configure.log" ||
  { cat "$WORK/configure.log" >&2; exit 1; }
cmake --build "$WORK/build" >"$WORK/build.log" || { cat "$WORK/build.log" >&2; exit 1; }
cmake --install "$WORK/build" >/dev/null
# The consumer must not see the source tree's data through the environment.
unset SABIOM_DATA_DIR
"$PREFIX/bin/app" "$WORK/out" | tee "$WORK/run.log"
grep -qx "rig: $PREFIX/share/sabiom/rig/default.json" "$WORK/run.log" ||
  { echo "install_test: the example did not read the installed rig" >&2; exit 1; }
[ -s "$WORK/out/skin.ply" ] || { echo "install_test: no $WORK/out/skin.ply" >&2; exit 1; }
if [ -n "$PYTHON" ]; then
  got="$(cd "$WORK" && PYTHONPATH="$PREFIX/lib/python3/dist-packages" "$PYTHON" -c \
    'import sabiom; print(sabiom.__file__); print(sabiom.data_dir())')"
  echo "$got"
  [ "$(echo "$got" | tail -1)" = "$PREFIX/share/sabiom" ] ||
    { echo "install_test: the installed Python module does not read $PREFIX/share/sabiom" >&2; exit 1; }
fi
echo "install_test: passed"
