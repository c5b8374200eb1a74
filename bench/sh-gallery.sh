#!/usr/bin/env bash
# sh galleries: engine, vtkjs_lidc2 and the smoke cloud, two sheets.
#
#   bench/sh-gallery.sh [BUILD_DIR] [OUT_DIR] [SHEETS]
#
# SHEETS: which sheets, default "sky light area".
# OUT_DIR/gallery-sh.png (5 tiles of 200 px per row): the procedural sky
# with 2, 3 and 4 SH bands (global visibility); one directional light L1 =
# dir:-0.5,-1,-0.7 with 4 bands and no ambient light (ka = 0); pwi under
# that light and material.
# OUT_DIR/gallery-sh-light.png (8 tiles of 150 px per row), no ambient:
# sh with 2, 3 and 4 bands and pwi under L1; then sh with 4 bands and pwi
# under L1 turned by 120 and 240 degrees about +y.
# OUT_DIR/gallery-sh-area.png (5 tiles of 150 px per row), no ambient, L1
# as an area light: sh with 4 bands under L1 itself and under cones of 10
# and 30 degrees about it (cone:...:10, :30), then path (single
# scattering, 256 samples per pixel) under L1 and under the 30-degree cone:
# the ground truth for the first and the last sh tile.
# Prints each command with its update and frame times. Each svi render is
# its own process, so each recomputes the visibility; in one renderer a
# light change costs none (docs/rendering.md, "sh"). Default OUT_DIR:
# docs/images. Run from the repository root.
set -euo pipefail
build=${1:-build}
out=${2:-docs/images}
sheets=${3:-"sky light area"}
svi=${SVI:-$build/tools/svi}
sheet="$build/bench/svi_contact_sheet"
data=../shared/data
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
[ -d "$data" ] || { echo "sh-gallery.sh: $data is absent" >&2; exit 1; }
export LP_NUM_THREADS=${LP_NUM_THREADS:-2}
l1="dir:-0.5,-1,-0.7" l2="dir:0.856,-1,-0.083" l3="dir:-0.356,-1,0.783"
c10="cone:-0.5,-1,-0.7:10" c30="cone:-0.5,-1,-0.7:30"
dark="--material 0,0.75,0.35,32"

# name | source and convert options | render options (preset, camera)
cases=(
  "engine|$data/opensci/engine.nii.gz|--tf ct-bone"
  "lidc2|$data/vtkjs_lidc2/LIDC2.nhdr|--tf ct-soft --view 0.45,-1,0.35 --up 0,0,1"
  "smoke|$data/openvdb_samples/smoke.vdb|--tf cloud"
)
sky=(
  "sky-2|--technique sh --sh-bands 2"
  "sky-3|--technique sh --sh-bands 3"
  "sky-4|--technique sh --sh-bands 4"
  "dir-4|--technique sh --sh-bands 4 --env uniform $dark --light $l1"
  "pwi|--technique pwi $dark --light $l1"
)
turned=(
  "sh2-l1|--technique sh --sh-bands 2 --env uniform $dark --light $l1"
  "sh3-l1|--technique sh --sh-bands 3 --env uniform $dark --light $l1"
  "sh4-l1|--technique sh --sh-bands 4 --env uniform $dark --light $l1"
  "pwi-l1|--technique pwi $dark --light $l1"
  "sh4-l2|--technique sh --sh-bands 4 --env uniform $dark --light $l2"
  "pwi-l2|--technique pwi $dark --light $l2"
  "sh4-l3|--technique sh --sh-bands 4 --env uniform $dark --light $l3"
  "pwi-l3|--technique pwi $dark --light $l3"
)

area=(
  "sh4-l1|--technique sh --sh-bands 4 --env uniform $dark --light $l1"
  "sh4-c10|--technique sh --sh-bands 4 --env uniform $dark --light $c10"
  "sh4-c30|--technique sh --sh-bands 4 --env uniform $dark --light $c30"
  "path-l1|--technique path --bounces 1 --spp 256 $dark --light $l1"
  "path-c30|--technique path --bounces 1 --spp 256 $dark --light $c30"
)
want() { [[ " $sheets " == *" $1 "* ]]; }

# render NAME STORE_OPTS TAG RENDER_OPTS: one tile, its command and times printed.
render() {
  local png="$work/$1-$3.png"
  # shellcheck disable=SC2086  # the option strings are word lists on purpose
  "$svi" render "$work/$1.vdb" -o "$png" --size 256x256 $2 $4 2>"$work/log" || { cat "$work/log" >&2; exit 1; }
  echo "svi render $1.vdb --size 256x256 $2 $4    # $(grep -o 'updated in [0-9.]* s' "$work/log" || true), $(grep -o 'frame [0-9.]* s' "$work/log")"
}

skyTiles="" turnedTiles="" areaTiles=""
for c in "${cases[@]}"; do
  IFS='|' read -r name src opts <<<"$c"
  # shellcheck disable=SC2086
  "$svi" convert $src "$work/$name.vdb" >/dev/null 2>&1
  want sky && for r in "${sky[@]}"; do
    IFS='|' read -r tag ropts <<<"$r"
    render "$name" "$opts" "$tag" "$ropts"
    skyTiles+=" $name-$tag=$work/$name-$tag.png"
  done
  want light && for r in "${turned[@]}"; do
    IFS='|' read -r tag ropts <<<"$r"
    render "$name" "$opts" "$tag" "$ropts"
    turnedTiles+=" $name-$tag=$work/$name-$tag.png"
  done
  want area && for r in "${area[@]}"; do
    IFS='|' read -r tag ropts <<<"$r"
    render "$name" "$opts" "$tag" "$ropts"
    areaTiles+=" $name-$tag=$work/$name-$tag.png"
  done
done
# shellcheck disable=SC2086
if want sky; then "$sheet" "$out/gallery-sh.png" 5 --tile 200 $skyTiles; echo "wrote $out/gallery-sh.png"; fi
# shellcheck disable=SC2086
if want light; then "$sheet" "$out/gallery-sh-light.png" 8 --tile 150 $turnedTiles; echo "wrote $out/gallery-sh-light.png"; fi
# shellcheck disable=SC2086
if want area; then "$sheet" "$out/gallery-sh-area.png" 5 --tile 150 $areaTiles; echo "wrote $out/gallery-sh-area.png"; fi
