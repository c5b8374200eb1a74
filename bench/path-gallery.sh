#!/usr/bin/env bash
# Path-traced ground truth beside the techniques that approximate it: the
# cloud, smoke.vdb and engine under one directional light and the uniform
# environment ka La, rendered with path (to a target noise), pwi, lao and
# phong, tiled into one sheet: a row per data set, a column per technique.
#
#   bench/path-gallery.sh [BUILD_DIR] [OUT_DIR]    (env: SIZE=192 ERROR=0.03)
#
# OUT_DIR (default docs/images) gets path-gallery.png; each render's command
# and time is printed. path multiple-scatters (8 bounces); pwi and lao have
# one bounce's worth of light (pwi: the light's transmittance plus ka La
# unoccluded; lao: occlusion-only ambient light, La times the local ambient
# occlusion, no light) and phong no shadows at all: the sheet shows what
# each leaves out. Run from the repository root.
set -euo pipefail
build=${1:-build}
out=${2:-docs/images}
size=${SIZE:-192}
error=${ERROR:-0.03}
svi="$build/tools/svi"
sheet="$build/bench/svi_contact_sheet"
data=../shared/data
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
[ -d "$data" ] || { echo "path-gallery.sh: $data is absent (the shared data sets sit beside the repository)" >&2; exit 1; }
mkdir -p "$out"
light="dir:-0.5,-1,-0.3:1"

"$svi" generate cloud "$work/cloud.vdb" >/dev/null
"$svi" convert "$data/openvdb_samples/smoke.vdb" "$work/smoke.vdb" >/dev/null 2>&1
"$svi" convert "$data/opensci/engine.nii.gz" "$work/engine.vdb" >/dev/null 2>&1
# name | render options (preset, camera)
cases=(
  "cloud|--tf cloud"
  "smoke|--tf cloud"
  "engine|--tf ct-bone"
)
tiles=""
for c in "${cases[@]}"; do
  IFS='|' read -r name opts <<<"$c"
  for t in path pwi lao phong; do
    extra=""
    [ "$t" = path ] && extra="--spp 16 --target-error $error --max-spp 8192"
    png="$work/$name-$t.png"
    # shellcheck disable=SC2086  # the option strings are word lists on purpose
    t0=$(date +%s.%N)
    "$svi" render "$work/$name.vdb" -o "$png" --technique "$t" \
      --size "${size}x$size" --light "$light" $opts $extra >"$work/log" 2>&1 || { cat "$work/log" >&2; exit 1; }
    seconds=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
    spp=$(grep -o '[0-9]* spp' "$work/log" | tail -1 || true)
    echo "svi render $name.vdb --technique $t --size ${size}x$size --light $light $opts $extra    # $seconds s${spp:+, $spp}"
    tiles+=" $name-$t=$png"
  done
done
# shellcheck disable=SC2086
"$sheet" "$out/path-gallery.png" 4 $tiles
echo "wrote $out/path-gallery.png ($(stat -c %s "$out/path-gallery.png") bytes)"
