#!/usr/bin/env bash
# The layers of docs/ARCHITECTURE.md, checked on the build: (1) no library archive holds a symbol
# (defined or used) of a third-party library above its layer (dlib, libav, EGL/OpenGL, libpng,
# CHOLMOD); (2) no header or source of a module includes a public header of a higher module.
# Usage: layers_test.sh SOURCE core.a tissue.a physics.a rig.a io.a render.a analysis.a
set -euo pipefail
SRC="$1"
shift
modules=(core tissue physics rig io render analysis)
[ "$#" -eq "${#modules[@]}" ] || { echo "layers_test: expected ${#modules[@]} archives" >&2; exit 2; }
# The symbols (mangled, as the linker sees them) of the libraries each layer may not use: dlib
# (C++, namespace dlib; tinygltf's own tinygltf::dlib is not it), libav, EGL, libepoxy (OpenGL), libpng, CHOLMOD.
dlib='^_ZN[KVRO]*4dlib' av='^(av_|avcodec_|avformat_|avio_|sws_)' gl='^(egl[A-Z]|epoxy_)' png='^png_'
cholmod='^cholmod_'
declare -A forbidden=(
  [core]="$dlib|$av|$gl|$png|$cholmod"
  [tissue]="$dlib|$av|$gl|$png|$cholmod"
  [physics]="$dlib|$av|$gl|$png"
  [rig]="$dlib|$av|$gl|$png"
  [io]="$dlib|$av|$gl|$png"
  [render]="$dlib"
  [analysis]=''
)
status=0
for k in "${!modules[@]}"; do
  m="${modules[$k]}"
  archive="$1"
  shift
  pattern="${forbidden[$m]}"
  [ -n "$pattern" ] || continue
  found="$(nm "$archive" 2>/dev/null | awk 'NF >= 2 {print $NF}' | grep -E "$pattern" | sort -u | head -5 || true)"
  if [ -n "$found" ]; then
    echo "layers_test: $archive ($m) holds symbols of a library above its layer:" >&2
    echo "$found" >&2
    status=1
  else
    echo "layers_test: $m: $(nm "$archive" | wc -l) symbols, none of ${pattern}"
  fi
done
# Includes: a file of module k may include sabiom/<module j>/ only for j <= k; render and io are
# side by side (neither includes the other), analysis is above render.
rank() {
  case "$1" in
    core) echo 0 ;; tissue) echo 1 ;; physics) echo 2 ;; rig) echo 3 ;; io) echo 4 ;;
    render) echo 4 ;; analysis) echo 5 ;; *) echo 99 ;;
  esac
}
for m in "${modules[@]}"; do
  for f in "$SRC"/include/sabiom/"$m"/*.hpp "$SRC"/src/"$m"/*.[ch]pp; do
    [ -f "$f" ] || continue
    while read -r inc; do
      if [ "$(rank "$inc")" -gt "$(rank "$m")" ] || { [ "$m" = io ] && [ "$inc" = render ]; } ||
        { [ "$m" = render ] && [ "$inc" = io ]; }; then
        echo "layers_test: ${f#"$SRC"/} ($m) includes sabiom/$inc/" >&2
        status=1
      fi
    done < <(grep -oE '#include [<"]sabiom/[a-z_]+/' "$f" | sed -E 's#.*sabiom/##; s#/$##')
  done
done
[ "$status" -eq 0 ] && echo "layers_test: passed"
exit "$status"
