#!/usr/bin/env bash
# sh under a rotating directional light, beside pwi: engine, vtkjs_lidc2 and
# the smoke cloud, no ambient light (ka = 0), global visibility.
#
#   bench/sh-light-gallery.sh [BUILD_DIR] [OUT_DIR]
#
# Columns: sh with 2, 3 and 4 bands and pwi under light L1 = dir:-0.5,-1,-0.7;
# then sh with 4 bands and pwi under L1 turned by 120 and 240 degrees about
# +y. Writes OUT_DIR/gallery-sh-light.png (8 tiles of 150 px per row) and
# prints each command with its update and frame times. Each svi render is
# its own process, so each recomputes the visibility; in one renderer a
# light change costs none (docs/rendering.md, "sh"). Run from the
# repository root.
set -euo pipefail
build=${1:-build}
out=${2:-docs/images}
svi=${SVI:-$build/tools/svi}
sheet="$build/bench/svi_contact_sheet"
data=../shared/data
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
[ -d "$data" ] || { echo "sh-light-gallery.sh: $data is absent" >&2; exit 1; }
export LP_NUM_THREADS=${LP_NUM_THREADS:-2}
l1="dir:-0.5,-1,-0.7" l2="dir:0.856,-1,-0.083" l3="dir:-0.356,-1,0.783"
mat="--material 0,0.75,0.35,32"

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
    "sh2-l1|--technique sh --sh-bands 2 --env uniform --light $l1"
    "sh3-l1|--technique sh --sh-bands 3 --env uniform --light $l1"
    "sh4-l1|--technique sh --sh-bands 4 --env uniform --light $l1"
    "pwi-l1|--technique pwi --light $l1"
    "sh4-l2|--technique sh --sh-bands 4 --env uniform --light $l2"
    "pwi-l2|--technique pwi --light $l2"
    "sh4-l3|--technique sh --sh-bands 4 --env uniform --light $l3"
    "pwi-l3|--technique pwi --light $l3"
  )
  for r in "${runs[@]}"; do
    IFS='|' read -r tag ropts <<<"$r"
    png="$work/$name-$tag.png"
    # shellcheck disable=SC2086
    "$svi" render "$work/$name.vdb" -o "$png" --size 256x256 $opts $mat $ropts 2>"$work/log" ||
      { cat "$work/log" >&2; exit 1; }
    echo "svi render $name.vdb --size 256x256 $opts $mat $ropts    # $(grep -o 'updated in [0-9.]* s' "$work/log" || true), $(grep -o 'frame [0-9.]* s' "$work/log")"
    tiles+=" $name-$tag=$png"
  done
done
# shellcheck disable=SC2086
"$sheet" "$out/gallery-sh-light.png" 8 --tile 150 $tiles
echo "wrote $out/gallery-sh-light.png ($(stat -c %s "$out/gallery-sh-light.png") bytes)"
