#!/usr/bin/env bash
# Issue 9's gallery: engine, vtkjs_lidc2 and the cloud rendered with phong,
# lao and pwi side by side under one directional light, tiled into one
# sheet: a row per data set, a column per technique. phong shades by the
# gradient only; lao is occlusion-only ambient light (it takes no light);
# pwi shadows the light through the volume (global transmittance).
#
#   bench/illumination-gallery.sh [BUILD_DIR] [OUT_DIR]    (env: SIZE=256)
#
# OUT_DIR (default docs/images) gets gallery-lao-pwi.png; each render's
# command, time and cache update time is printed. Run from the repository root.
set -euo pipefail
build=${1:-build}
out=${2:-docs/images}
size=${SIZE:-256}
svi="$build/tools/svi"
sheet="$build/bench/svi_contact_sheet"
data=../shared/data
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
[ -d "$data" ] || { echo "illumination-gallery.sh: $data is absent (the shared data sets sit beside the repository)" >&2; exit 1; }
mkdir -p "$out"
light="dir:-0.5,-1,-0.7:1"

"$svi" convert "$data/opensci/engine.nii.gz" "$work/engine.vdb" >/dev/null 2>&1
"$svi" convert "$data/vtkjs_lidc2/LIDC2.nhdr" "$work/lidc2.vdb" >/dev/null 2>&1
"$svi" generate cloud "$work/cloud.vdb" >/dev/null
# name | render options (preset, camera), as in bench/gallery.sh
cases=(
  "engine|--tf ct-bone"
  "lidc2|--tf ct-soft --view 0.45,-1,0.35 --up 0,0,1"
  "cloud|--tf cloud"
)
tiles=""
for c in "${cases[@]}"; do
  IFS='|' read -r name opts <<<"$c"
  for t in phong lao pwi; do
    png="$work/$name-$t.png"
    # shellcheck disable=SC2086  # the option strings are word lists on purpose
    t0=$(date +%s.%N)
    "$svi" render "$work/$name.vdb" -o "$png" --technique "$t" --size "${size}x$size" --light "$light" $opts \
      >"$work/log" 2>&1 || { cat "$work/log" >&2; exit 1; }
    seconds=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
    update=$(grep -o 'updated in [0-9.]* s' "$work/log" | tail -1 || true)
    echo "svi render $name.vdb --technique $t --size ${size}x$size --light $light $opts    # $seconds s${update:+, cache $update}"
    tiles+=" $name-$t=$png"
  done
done
# shellcheck disable=SC2086
"$sheet" "$out/gallery-lao-pwi.png" 3 $tiles
echo "wrote $out/gallery-lao-pwi.png ($(stat -c %s "$out/gallery-lao-pwi.png") bytes)"
