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
# occlusion, without the light's gradient terms) and phong no shadows at all: the sheet shows what
# each leaves out. Run from the repository root.
set -euo pipefail
# shellcheck source=bench/sheet.sh
. "$(dirname "$0")/sheet.sh"
sheet_setup path-gallery.sh "${1:-build}" "${2:-docs/images}"
size=${SIZE:-192}
error=${ERROR:-0.03}

"$svi" generate cloud "$work/cloud.vdb" >/dev/null
"$svi" convert "$data/openvdb_samples/smoke.vdb" "$work/smoke.vdb" >/dev/null 2>&1
"$svi" convert "$data/opensci/engine.nii.gz" "$work/engine.vdb" >/dev/null 2>&1
export LIGHT_lao=""  # the occlusion alone
export EXTRA_path="--spp 16 --target-error $error --max-spp 8192"
# name | render options (preset, camera)
render_sheet "$out/path-gallery.png" "dir:-0.5,-1,-0.3:1" "$size" "path pwi lao phong" \
  "cloud|--tf cloud" \
  "smoke|--tf cloud" \
  "engine|--tf ct-bone"
