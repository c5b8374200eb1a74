#!/usr/bin/env bash
# lao and pwi benchmark (not a test; issue 9's 256^3 figures): per technique
# the cache update, the fastest frame at 512^2 and the cache's bytes, with
# phong, which has no cache, beside them.
#
#   bench/lao-pwi-bench.sh [BUILD_DIR] [SIZE] [REPEAT]
#
# Generates the phantom at SIZE^3 (default 256) and runs
#   svi render STORE --technique T --size 512x512 --tf ct-soft --repeat REPEAT --stats
# on lavapipe with LP_NUM_THREADS=2. The cache update is what a transfer-
# function change costs (a new transfer function rebuilds the pool and the
# cache). A light change costs lao nothing (occlusion-only ambient light, it
# takes no light) and pwi a whole update (its segments run towards the
# light; Pwi.UpdatesOnLightChangeOnly asserts that a light change, and not a
# camera change, updates). Run from the repository root.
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
echo "| technique | transfer-function update (s) | light update (s) | cache (MiB) | cache bricks | frame 512² (s) |"
echo "|---|---|---|---|---|---|"
for t in phong lao pwi; do
  "$svi" render "$work/p.vdb" -o "$work/o.png" --technique "$t" --size 512x512 --tf ct-soft --repeat "$repeat" \
    --stats "$work/s.json" 2>/dev/null
  update=$(json "$work/s.json" "['cache']['update_seconds']")
  case $t in
    pwi) light=$update ;;
    *) light=0 ;;
  esac
  printf "| %s | %.2f | %.2f | %.1f | %s | %.3f |\n" "$t" "$update" "$light" \
    "$(json "$work/s.json" "['cache']['bytes'] / 1048576")" "$(json "$work/s.json" "['cache']['bricks']")" \
    "$(json "$work/s.json" "['frame_seconds_min']")"
done
