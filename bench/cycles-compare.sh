#!/usr/bin/env bash
# svi's path tracer side by side with Blender's Cycles on smoke.vdb, one
# scene given to both (docs/rendering.md, "path: against Blender Cycles"):
# the store's level 0 exported by `svi export` (raw values; each renderer
# applies the same opacity ramp per sample), svi's default camera for the
# store, one sun, the uniform environment ka La = 0.25, albedo 0.9, the
# isotropic phase, 8 bounces. svi renders to a target noise (--target-error);
# Cycles first renders a pilot to measure its noise per sample, then two
# seeds at the sample count predicted to reach the same noise. Reported:
# each renderer's time to that noise, and the image difference (svi's
# image against the mean of Cycles' two, with the noise that difference
# holds by itself).
#
#   bench/cycles-compare.sh [DATA_DIR] [OUT_DIR]    (env: SIZE=128 ERROR=0.02 STEP_RATE=1)
#
# Needs Debian's blender (installed here when missing and run as root).
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../shared/data}
OUT=${2:-cycles-out}
SIZE=${SIZE:-128}
ERROR=${ERROR:-0.02}
STEP_RATE=${STEP_RATE:-1}
SVI=build/tools/svi
DIFF=build/bench/svi_exr_diff
SMOKE="$DATA/openvdb_samples/smoke.vdb"
[ -f "$SMOKE" ] || { echo "cycles-compare: $SMOKE not found (pass the data folder)" >&2; exit 2; }
[ -x "$SVI" ] && [ -x "$DIFF" ] || { echo "cycles-compare: build svi first (ninja -C build)" >&2; exit 2; }
if ! command -v blender >/dev/null; then
    [ "$(id -u)" = 0 ] || { echo "cycles-compare: needs blender (apt-get install blender, as root)" >&2; exit 2; }
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q blender >/dev/null
fi
mkdir -p "$OUT"

"$SVI" convert "$SMOKE" "$OUT/smoke.svi" >/dev/null
"$SVI" export "$OUT/smoke.svi" "$OUT/smoke-values.vdb" >/dev/null
# The opacity ramp over the store's value range (0 to 5.71484), albedo 0.9.
VMAX=5.71484
cat >"$OUT/tf.json" <<EOF
{"svi_transfer_function": 1, "name": "smoke ramp", "points": [
 {"value": 0, "rgba": [0.9, 0.9, 0.9, 0]}, {"value": $VMAX, "rgba": [0.9, 0.9, 0.9, 0.5]}]}
EOF
# svi's framing of the store (printed by a 1-sample render) and delta_ref.
"$SVI" render "$OUT/smoke.svi" --technique path --spp 1 --size 8x8 -o "$OUT/frame.exr" --tf "$OUT/tf.json" >/dev/null 2>&1
CAMERA=$(exrheader "$OUT/frame.exr" | sed -n 's/^svi:camera (type string): "\(.*\)"/\1/p')
DELTA_REF=$(exrheader "$OUT/frame.exr" | sed -n 's/^svi:medium:deltaRef (type double): //p')
EYE=$(sed 's/.*eye=\([^ ]*\).*/\1/' <<<"$CAMERA")
TARGET=$(sed 's/.*target=\([^ ]*\).*/\1/' <<<"$CAMERA")
UP=$(sed 's/.*up=\([^ ]*\).*/\1/' <<<"$CAMERA")
FOV=$(sed 's/.*fov=\([^ ]*\).*/\1/' <<<"$CAMERA")
SUN="-0.431934,-0.863868,-0.259161"  # unit: (-0.5, -1, -0.3) normalised
cat >"$OUT/scene.json" <<EOF
{"vdb": "$OUT/smoke-values.vdb", "tf": [[0, 0], [$VMAX, 0.5]], "deltaRef": $DELTA_REF, "albedo": [0.9, 0.9, 0.9],
 "eye": [$EYE], "target": [$TARGET], "up": [$UP], "vfovDegrees": $FOV, "width": $SIZE, "height": $SIZE,
 "sun": {"direction": [$SUN], "intensity": 1}, "environment": [0.25, 0.25, 0.25], "bounces": 8,
 "stepRate": $STEP_RATE, "threads": $(nproc)}
EOF
echo "cycles-compare: camera $CAMERA, delta_ref $DELTA_REF, ${SIZE}x$SIZE, target noise $ERROR"

# svi: batches of 16 samples until the estimated relative error reaches ERROR.
t0=$(date +%s.%N)
"$SVI" render "$OUT/smoke.svi" --technique path --tf "$OUT/tf.json" --eye "$EYE" --target "$TARGET" --up "$UP" \
    --fov "$FOV" --light "dir:$SUN:1" --bounces 8 --size "${SIZE}x$SIZE" --spp 16 --target-error "$ERROR" \
    -o "$OUT/svi.exr" --stats "$OUT/svi-stats.json" >"$OUT/svi.log" 2>&1
t1=$(date +%s.%N)
SVI_SPP=$(exrheader "$OUT/svi.exr" | sed -n 's/^svi:spp (type string): "\(.*\)"/\1/p')
SVI_ERR=$(exrheader "$OUT/svi.exr" | sed -n 's/^svi:estimatedError (type string): "\(.*\)"/\1/p')
SVI_S=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }')
echo "cycles-compare: svi: $SVI_SPP spp, estimated error $SVI_ERR, $(printf %.1f "$SVI_S") s (process, start to EXR)"

cycles() {  # SAMPLES SEED OUT.exr -> the render's seconds
    blender -b --factory-startup -P bench/cycles-scene.py -- "$OUT/scene.json" "$3" "$1" "$2" 2>&1 |
        sed -n 's/^cycles: .*"seconds": \([0-9.]*\).*/\1/p'
}
# Pilot: two seeds at 64 samples; the noise of one render falls as 1/sqrt(samples).
PILOT=64
cycles $PILOT 1 "$OUT/pilot1.exr" >/dev/null
cycles $PILOT 2 "$OUT/pilot2.exr" >/dev/null
PILOT_NOISE=$("$DIFF" "$OUT/svi.exr" "$OUT/pilot1.exr" "$OUT/pilot2.exr" | sed 's/.*"noise_of_mean": \([0-9.e-]*\).*/\1/')
N=$(awk -v p=$PILOT -v n="$PILOT_NOISE" -v e="$ERROR" 'BEGIN { x = p * (n * sqrt(2) / e) ^ 2; printf "%d", x == int(x) ? x : int(x) + 1 }')
echo "cycles-compare: Cycles pilot: noise of one $PILOT-sample render $(awk -v n="$PILOT_NOISE" 'BEGIN { printf "%.4f", n * sqrt(2) }'); $N samples for $ERROR"
S1=$(cycles "$N" 1 "$OUT/cycles1.exr")
S2=$(cycles "$N" 2 "$OUT/cycles2.exr")
echo "cycles-compare: Cycles: $N samples, $S1 s and $S2 s (each render, scene sync included)"
RESULT=$("$DIFF" "$OUT/svi.exr" "$OUT/cycles1.exr" "$OUT/cycles2.exr" --png "$OUT/cycles.png" \
    --diff-png "$OUT/difference-x4.png" --diff-scale 4)
"$DIFF" "$OUT/cycles1.exr" "$OUT/svi.exr" --png "$OUT/svi.png" >/dev/null
echo "cycles-compare: svi against the mean of Cycles' two: $RESULT"
NOISE=$(sed 's/.*"noise_of_mean": \([0-9.e-]*\).*/\1/' <<<"$RESULT")
echo "cycles-compare: noise alone would give $(awk -v a="$SVI_ERR" -v b="$NOISE" 'BEGIN { printf "%.4f", sqrt(a * a + b * b) }') (svi's estimate and the Cycles mean's, in quadrature)"
cat >"$OUT/summary.json" <<EOF
{"size": $SIZE, "target_error": $ERROR, "svi": {"spp": $SVI_SPP, "estimated_error": $SVI_ERR, "seconds": $SVI_S},
 "cycles": {"samples": $N, "seconds": [$S1, $S2], "step_rate": $STEP_RATE, "pilot_noise_of_mean": $PILOT_NOISE},
 "difference": $RESULT}
EOF
build/bench/svi_contact_sheet "$OUT/side-by-side.png" 3 "svi path=$OUT/svi.png" "cycles=$OUT/cycles.png" \
    "difference x4=$OUT/difference-x4.png" >/dev/null
echo "cycles-compare: $OUT/summary.json, $OUT/side-by-side.png"
