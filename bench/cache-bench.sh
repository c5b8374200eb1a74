#!/usr/bin/env bash
# Benchmark of the techniques with a cache (not a test): on a 256^3 scene,
# the cache update (and its passes' shares), its bytes and the fastest 512^2 frame, for sh per band
# count, then for lao and pwi beside phong (issue 9's figures).
#
#   bench/cache-bench.sh [BUILD_DIR] [SIZE] [REPEAT]
#
# Generates the phantom at SIZE^3 (default 256) and runs, on lavapipe with
# LP_NUM_THREADS=2,
#   svi render STORE --technique sh --sh-bands B --size 512x512 --repeat REPEAT --stats
# for B = 2, 3, 4, then
#   svi render STORE --technique T --size 512x512 --tf ct-soft --repeat REPEAT --stats
# for T = phong, lao, pwi, pwi with --pwi-scatter 1 (its caches in four
# channels), and pwi with --stream (its light sweep, docs/rendering.md). The cache update is what a transfer-function
# change costs (a new transfer function rebuilds the pool and the caches).
# A light change: sh re-projects the light on the host (16 sums per light;
# a map once) and costs one frame, no update
# (Sh.LightChangesReprojectOnlyAndCachesAreAccounted asserts it); lao
# nothing (A takes no light; the lights' gradient terms are shading's;
# Lao.GradientLightsMatchTheReference asserts no update); pwi a whole
# update (its segments run towards the light; Pwi.UpdatesOnLightChangeOnly
# asserts that a light change, and not a camera change, updates).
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
# The update's passes and their seconds (--stats cache.pass_seconds), e.g. "segments 9.10, chains 3.20".
passes() {
  python3 -c "import json,sys; p=json.load(open(sys.argv[1]))['cache']['pass_seconds']; print(', '.join('%s %.2f' % kv for kv in p.items()) or '-')" "$1"
}
echo "| bands | visibility update (s) | of it, passes (s) | caches (MiB) | bricks | frame 512² (s) |"
echo "|---|---|---|---|---|---|"
for b in 2 3 4; do
  "$svi" render "$work/p.vdb" -o "$work/o.png" --technique sh --sh-bands "$b" --size 512x512 --repeat "$repeat" \
    --stats "$work/s.json" 2>/dev/null
  printf '| %s | %.1f | %s | %.1f | %s | %.2f |\n' "$b" "$(json "$work/s.json" "['cache']['update_seconds']")" \
    "$(passes "$work/s.json")" "$(json "$work/s.json" "['cache']['bytes']/1048576")" "$(json "$work/s.json" "['cache']['bricks']")" \
    "$(json "$work/s.json" "['frame_seconds_min']")"
done

echo
echo "| technique | transfer-function update (s) | of it, passes (s) | light update (s) | cache (MiB) | cache bricks | frame 512² (s) |"
echo "|---|---|---|---|---|---|---|"
for t in phong lao pwi pwi-scatter pwi-stream; do
  opts=(--technique "$t")
  [ "$t" = pwi-scatter ] && opts=(--technique pwi --pwi-scatter 1)
  # A streaming pool (no budget: it converges at level 0) takes pwi's light from the sweep.
  [ "$t" = pwi-stream ] && opts=(--technique pwi --stream)
  "$svi" render "$work/p.vdb" -o "$work/o.png" "${opts[@]}" --size 512x512 --tf ct-soft --repeat "$repeat" \
    --stats "$work/s.json" 2>/dev/null
  update=$(json "$work/s.json" "['cache']['update_seconds']")
  light=0
  [ "${t%-*}" = pwi ] && light=$update
  # The last frame: a streaming pool's first frames are on coarser stand-ins.
  printf "| %s | %.2f | %s | %.2f | %.1f | %s | %.3f |\n" "$t" "$update" "$(passes "$work/s.json")" "$light" \
    "$(json "$work/s.json" "['cache']['bytes'] / 1048576")" "$(json "$work/s.json" "['cache']['bricks']")" \
    "$(json "$work/s.json" "['frame_seconds_all'][-1] if '$t' == 'pwi-stream' else j['frame_seconds_min']")"
done
