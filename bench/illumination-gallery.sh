#!/usr/bin/env bash
# Issue 9's gallery: engine, vtkjs_lidc2 and the cloud rendered with phong,
# lao and pwi side by side under one directional light, tiled into one
# sheet: a row per data set, a column per technique. phong shades by the
# gradient only; lao replaces phong's constant ambient term by the local
# ambient occlusion and keeps the light's gradient terms (as in the papers);
# pwi shadows the light through the volume (global transmittance).
#
#   bench/illumination-gallery.sh [BUILD_DIR] [OUT_DIR]    (env: SIZE=256)
#
# OUT_DIR (default docs/images) gets gallery-lao-pwi.png; each render's
# command, time and cache update time is printed. Run from the repository root.
set -euo pipefail
# shellcheck source=bench/sheet.sh
. "$(dirname "$0")/sheet.sh"
sheet_setup illumination-gallery.sh "${1:-build}" "${2:-docs/images}"

"$svi" convert "$data/opensci/engine.nii.gz" "$work/engine.vdb" >/dev/null 2>&1
"$svi" convert "$data/vtkjs_lidc2/LIDC2.nhdr" "$work/lidc2.vdb" >/dev/null 2>&1
"$svi" generate cloud "$work/cloud.vdb" >/dev/null
# name | render options (preset, camera), as in bench/gallery.sh
render_sheet "$out/gallery-lao-pwi.png" "dir:-0.5,-1,-0.7:1" "${SIZE:-256}" "phong lao pwi" \
  "engine|--tf ct-bone" \
  "lidc2|--tf ct-soft --view 0.45,-1,0.35 --up 0,0,1" \
  "cloud|--tf cloud"
