#!/usr/bin/env bash
# sh benchmark (not a test): the visibility update and the frame on a 256^3
# scene, per band count.
#
#   bench/sh-bench.sh [BUILD_DIR] [SIZE] [REPEAT]
#
# Generates the phantom at SIZE^3 (default 256) and runs
#   svi render STORE --technique sh --sh-bands B --size 512x512 --repeat REPEAT --stats
# for B = 2, 3, 4 on lavapipe with LP_NUM_THREADS=2. It reports the cache
# update (what a transfer-function change costs: a new transfer function
# rebuilds the pool and both caches), the caches' bytes, and the fastest
# frame. A light rotation or a new environment re-projects the light on the
# host (16 sums per light; the map once) and costs one such frame, no
# update (Sh.LightChangesReprojectOnlyAndCachesAreAccounted asserts it).
# Run from the repository root.
set -euo pipefail
build=${1:-build}
size=${2:-256}
repeat=${3:-2}
svi=${SVI:-$build/tools/svi}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export LP_NUM_THREADS=2
"$svi" generate phantom "$work/p.vdb" --size "$size" >/dev/null 2>&1
json() { python3 -c "import json,sys; j=json.load(open(sys.argv[1])); print(j$2)" "$1"; }
echo "| bands | visibility update (s) | caches (MiB) | bricks | frame 512² (s) |"
echo "|---|---|---|---|---|"
for b in 2 3 4; do
  "$svi" render "$work/p.vdb" -o "$work/o.png" --technique sh --sh-bands "$b" --size 512x512 --repeat "$repeat" \
    --stats "$work/s.json" 2>/dev/null
  printf '| %s | %.1f | %.1f | %s | %.2f |\n' "$b" "$(json "$work/s.json" "['cache']['update_seconds']")" \
    "$(json "$work/s.json" "['cache']['bytes']/1048576")" "$(json "$work/s.json" "['cache']['bricks']")" \
    "$(json "$work/s.json" "['frame_seconds_min']")"
done
