#!/usr/bin/env bash
# Gallery: every shared data set, converted and rendered with ea and phong.
#
#   bench/gallery.sh [BUILD_DIR] [OUT_DIR]
#
# Converts each data set in ../shared/data (relative to the repository root)
# into a temporary store, renders it at 256x256 with both techniques, keeps
# tiles them into one contact sheet per technique: OUT_DIR/gallery-ea.png and
# OUT_DIR/gallery-phong.png (tiles box-filtered to 150 px to keep each sheet
# small; SINGLES=DIR keeps the 256x256 images there). Default OUT_DIR: docs/images.
# The preset and camera per data set are in the table below; docs/gallery.md
# explains the choices. Run from the repository root.
set -euo pipefail
build=${1:-build}
out=${2:-docs/images}
svi="$build/tools/svi"
sheet="$build/bench/svi_contact_sheet"
data=../shared/data
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
if [ ! -d "$data" ]; then
  echo "gallery.sh: $data is absent (the shared data sets sit beside the repository)" >&2
  exit 1
fi
singles=${SINGLES:-$work}
mkdir -p "$out" "$singles"
export LP_NUM_THREADS=${LP_NUM_THREADS:-2}

# name | source and convert options | render options (preset, camera)
cases=(
  "lidc2|$data/vtkjs_lidc2/LIDC2.nhdr|--tf ct-soft --view 0.45,-1,0.35 --up 0,0,1"
  "headsq|$data/vtk_headsq/quarter.nhdr|--tf ct-bone --view 0.6,-1,-0.15 --up 0,0,-1"
  "headmr|$data/vtk_headmr/HeadMRVolume.mhd|--tf mri-skin --view 0.7,-1,0.2 --up 0,0,1 --zoom 1.1"
  "engine|$data/opensci/engine.nii.gz|--tf ct-bone"
  "fuel|$data/opensci/fuel.nii.gz|--tf fire --zoom 1.2"
  "colin27|$data/colin27/ch2.nii.gz|--tf mri-skin --view 0.8,1,-0.25 --up 0,0,1"
  "bucky|$data/cuda_bucky/Bucky_32x32x32_uint8.raw --dims 32,32,32 --type u8|--tf fire --zoom 1.3"
  "smoke|$data/openvdb_samples/smoke.vdb|--tf cloud"
)

declare -A tiles=([ea]="" [phong]="")
for c in "${cases[@]}"; do
  IFS='|' read -r name src opts <<<"$c"
  # shellcheck disable=SC2086  # the option strings are word lists on purpose
  "$svi" convert $src "$work/$name.vdb" >/dev/null 2>&1
  for t in ea phong; do
    png="$singles/$name-$t.png"
    # shellcheck disable=SC2086
    "$svi" render "$work/$name.vdb" -o "$png" --technique "$t" --size 256x256 $opts 2>"$work/log" ||
      { cat "$work/log" >&2; exit 1; }
    echo "svi render $name.vdb --technique $t --size 256x256 $opts    # $(grep -o 'frame [0-9.]* s' "$work/log")"
    tiles[$t]+=" $name=$png"
  done
done
for t in ea phong; do
  # shellcheck disable=SC2086
  "$sheet" "$out/gallery-$t.png" 4 --tile 150 ${tiles[$t]}
  echo "wrote $out/gallery-$t.png ($(stat -c %s "$out/gallery-$t.png") bytes)"
done
