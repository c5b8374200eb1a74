#!/usr/bin/env bash
# sh gallery: engine, vtkjs_lidc2 and the smoke cloud under the procedural
# sky with 2, 3 and 4 SH bands, under one directional light with 4 bands
# (global visibility, no ambient: ka = 0), and pwi under that same light.
#
#   bench/sh-gallery.sh [BUILD_DIR] [OUT_DIR]
#
# Writes OUT_DIR/gallery-sh.png (one row per data set, 5 tiles of 200 px)
# and prints each render's command with its update and frame times.
# Default OUT_DIR: docs/images. Run from the repository root.
set -euo pipefail
build=${1:-build}
out=${2:-docs/images}
svi=${SVI:-$build/tools/svi}
sheet="$build/bench/svi_contact_sheet"
data=../shared/data
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
[ -d "$data" ] || { echo "sh-gallery.sh: $data is absent" >&2; exit 1; }
export LP_NUM_THREADS=${LP_NUM_THREADS:-2}
light="dir:-0.5,-1,-0.7"

# name | source and convert options | render options (preset, camera)
cases=(
  "engine|$data/opensci/engine.nii.gz|--tf ct-bone"
  "lidc2|$data/vtkjs_lidc2/LIDC2.nhdr|--tf ct-soft --view 0.45,-1,0.35 --up 0,0,1"
  "smoke|$data/openvdb_samples/smoke.vdb|--tf cloud"
)
tiles=""
for c in "${cases[@]}"; do
  IFS='|' read -r name src opts <<<"$c"
  # shellcheck disable=SC2086  # the option strings are word lists on purpose
  "$svi" convert $src "$work/$name.vdb" >/dev/null 2>&1
  runs=(
    "sky-2|--technique sh --sh-bands 2"
    "sky-3|--technique sh --sh-bands 3"
    "sky-4|--technique sh --sh-bands 4"
    "dir-4|--technique sh --sh-bands 4 --env uniform --material 0,0.75,0.35,32 --light $light"
    "pwi|--technique pwi --material 0,0.75,0.35,32 --light $light"
  )
  for r in "${runs[@]}"; do
    IFS='|' read -r tag ropts <<<"$r"
    png="$work/$name-$tag.png"
    # shellcheck disable=SC2086
    "$svi" render "$work/$name.vdb" -o "$png" --size 256x256 $opts $ropts 2>"$work/log" ||
      { cat "$work/log" >&2; exit 1; }
    echo "svi render $name.vdb --size 256x256 $opts $ropts    # $(grep -o 'updated in [0-9.]* s' "$work/log" || true), $(grep -o 'frame [0-9.]* s' "$work/log")"
    tiles+=" $name-$tag=$png"
  done
done
# shellcheck disable=SC2086
"$sheet" "$out/gallery-sh.png" 5 --tile 200 $tiles
echo "wrote $out/gallery-sh.png ($(stat -c %s "$out/gallery-sh.png") bytes)"
