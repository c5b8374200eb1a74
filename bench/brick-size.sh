#!/usr/bin/env bash
# Brick size: apron overhead against selection granularity.
#
#   bench/brick-size.sh [BUILD_DIR]
#
# For each shared data set and generated scene, converts with 16^3, 32^3 and
# 64^3 bricks and prints, for level 0:
#   stored   fraction of the volume's voxels that lie in stored bricks
#            (smaller bricks skip empty space more finely)
#   apron    device bytes with a one-voxel apron per brick, (B+2)^3 per brick,
#            relative to the volume's voxels (what the renderer uploads)
#   bricks   stored brick count (page-table entries, per-brick stats, requests)
# Needs python3 to read `svi info --json`.
set -euo pipefail
build=${1:-build}
svi="$build/tools/svi"
data=../shared/data
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

inputs=()
[ -d "$data" ] && inputs+=(
  "lidc2:$data/vtkjs_lidc2/LIDC2.nhdr"
  "headsq:$data/vtk_headsq/quarter.nhdr"
  "engine:$data/opensci/engine.nii.gz"
  "colin27:$data/colin27/ch2.nii.gz"
  "smoke:$data/openvdb_samples/smoke.vdb")
"$svi" generate sparse "$work/sparse.raw" --size 512 >/dev/null 2>&1
"$svi" generate cloud "$work/cloud.raw" --size 256 >/dev/null 2>&1
inputs+=("sparse512:$work/sparse.raw --dims 512,512,512 --type u8" "cloud256:$work/cloud.raw --dims 256,256,256 --type f32")

printf "%-10s %6s %8s %8s %9s\n" "data" "brick" "stored" "apron" "bricks"
for entry in "${inputs[@]}"; do
  name=${entry%%:*}; rest=${entry#*:}
  for b in 16 32 64; do
    # shellcheck disable=SC2086
    "$svi" convert $rest "$work/s.vdb" --brick "$b" >/dev/null 2>&1
    "$svi" info "$work/s.vdb" --json | python3 -c '
import json, sys
j = json.load(sys.stdin); b = j["brick_size"]; l0 = j["levels"][0]
vox = l0["dims"][0] * l0["dims"][1] * l0["dims"][2]
print("%-10s %6d %7.1f%% %7.1f%% %9d" % (sys.argv[1], b, 100.0 * l0["stored_bricks"] * b**3 / vox,
      100.0 * l0["stored_bricks"] * (b + 2)**3 / vox, l0["stored_bricks"]))' "$name"
  done
done
