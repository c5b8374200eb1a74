#!/usr/bin/env bash
# path's speed on a 256³ scene at 512²: medium lookups and paths per second,
# and the time to a target noise (docs/rendering.md, "path: speed").
#
#   bench/path-speed.sh [BUILD_DIR] [OUT_DIR]    (env: SCENE=cloud SIZE=512 ERRORS="0.1 0.05")
#
# Renders the 256³ scene (svi generate, 32³ bricks) with path, 8 bounces,
# the default light and the uniform environment, in batches of 16 spp until
# each target relative error (--target-error), and prints per target the
# samples per pixel, the wall time, the medium lookups per second (the
# renderer's "samples" count: free-path and shadow-ray evaluations of the
# medium) and the paths per second; then the time to 1 % that the noise's
# 1/sqrt(spp) law predicts from the last target, which the batches' own
# progress lines confirm (error against spp).
set -euo pipefail
build=${1:-build}
out=${2:-path-speed-out}
scene=${SCENE:-cloud}
size=${SIZE:-512}
errors=${ERRORS:-0.1 0.05}
svi="$build/tools/svi"
mkdir -p "$out"
"$svi" generate "$scene" "$out/$scene.vdb" --size 256 >/dev/null
for e in $errors; do
  t0=$(date +%s.%N)
  "$svi" render "$out/$scene.vdb" --technique path --size "${size}x$size" --spp 16 --target-error "$e" \
    -o "$out/$scene-$e.exr" --stats "$out/$scene-$e.json" >"$out/$scene-$e.log" 2>&1
  t1=$(date +%s.%N)
  read -r spp reached lookups < <(python3 -c "import json,sys; j=json.load(open(sys.argv[1])); p=j['quality']['progressive']
print(p['spp'], p['estimated_error'], j['samples_taken'])" "$out/$scene-$e.json")
  awk -v s="$spp" -v r="$reached" -v a="$t0" -v b="$t1" -v n="$lookups" -v px=$((size * size)) -v e="$e" 'BEGIN {
    t = b - a
    printf "path-speed: target %s: %d spp, estimated %s, %.1f s, %.2f M medium lookups/s, %.3f M paths/s; ", e, s, r, t, n / t / 1e6, s * px / t / 1e6
    printf "1 %% predicted at %.0f spp, %.0f s\n", s * (r / 0.01) ^ 2, t * (r / 0.01) ^ 2
  }'
done
grep "svi render: path:" "$out/$scene-${errors##* }.log" | tail -4
