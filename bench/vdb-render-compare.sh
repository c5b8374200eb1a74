#!/usr/bin/env bash
# pwi beside OpenVDB's vdb_render on smoke.vdb (issue 9): one medium, one
# light, one camera, one image size, and the time of each, cache update
# included.
#
#   bench/vdb-render-compare.sh [BUILD_DIR] [SIZE]
#       (env: SIGMA_A=0.1 SIGMA_S=1.5, vdb_render's default coefficients)
#
# The scene, the same in both:
# - the medium: smoke.vdb's density v, extinction sigma_t = v (SIGMA_A +
#   SIGMA_S) per voxel, albedo SIGMA_S / (SIGMA_A + SIGMA_S): svi's
#   `--tf medium:SIGMA_A,SIGMA_S` (docs/transfer-function.md) on the store
#   `svi convert` makes of the file, vdb_render's -absorb and -scatter on
#   the file itself (its voxels are cubes, so per voxel is per delta_ref);
# - single scattering from one directional light of intensity 1, phase 1,
#   no ambient light: vdb_render adds albedo * L * T_light * T * (1 - dT) per
#   step, pwi c (La ka + Ll T_l) with ka 0 (--material 0,0,0,1), c the albedo;
#   vdb_render's in-scattering along the shadow ray is off (-gain 0);
# - the light: vdb_render's -light 0.3,0.3,0 (towards the light), svi's
#   dir:-0.3,-0.3,0 (the direction it travels);
# - svi's default camera (eye, target, up, field of view from --stats);
#   a primary step of one voxel in both.
# The reference is vdb_render with fine steps (primary 0.25, shadow 0.25
# voxels) and no early termination (-cutoff 0). Against it: svi pwi at its
# defaults (segments of 8, step 0.5), and vdb_render at its own defaults
# (shadow step 3 voxels, cutoff 0.005: rays end where T^2 < 0.005) and at
# shadow step 1. Times: svi's whole render (pool build, cache update and
# frame, from --stats), vdb_render's ray-tracing time from -v (its file
# reading excluded). Run from the repository root.
set -euo pipefail
build=${1:-build}
n=${2:-256}
sa=${SIGMA_A:-0.1}
ss=${SIGMA_S:-1.5}
svi="$build/tools/svi"
diff="$build/bench/svi_exr_diff"
smoke=../shared/data/openvdb_samples/smoke.vdb
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export LP_NUM_THREADS=2
command -v vdb_render >/dev/null || { echo "vdb-render-compare.sh: vdb_render not found (apt-get install libopenvdb-tools)" >&2; exit 1; }
[ -f "$smoke" ] || { echo "vdb-render-compare.sh: $smoke is absent" >&2; exit 1; }

json() { python3 -c "import json,sys; j=json.load(open(sys.argv[1])); print(j$2)" "$1"; }
camfield() { tr ' ' '\n' <<<"$1" | sed -n "s/^$2=//p"; }
echo "machine: $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')); LP_NUM_THREADS=$LP_NUM_THREADS"
echo "vdb_render: $(vdb_render -version 2>&1 | head -1); medium sigma_a $sa, sigma_s $ss per voxel; ${n}x$n"

"$svi" convert "$smoke" "$work/smoke.vdb" >/dev/null 2>&1
t0=$(date +%s.%N)
"$svi" render "$work/smoke.vdb" -o "$work/svi.exr" --technique pwi --tf "medium:$sa,$ss" --light dir:-0.3,-0.3,0:1 \
  --material 0,0,0,1 --step 1 --size "${n}x$n" --stats "$work/s.json" 2>"$work/log" || { cat "$work/log" >&2; exit 1; }
svi_wall=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.2f", b - a }')
update=$(json "$work/s.json" "['cache']['update_seconds']")
frame=$(json "$work/s.json" "['frame_seconds_min']")
build_s=$(json "$work/s.json" "['pool_build_seconds']")
cam=$(json "$work/s.json" "['camera']")

vdb() {  # OUT SHADOWSTEP STEP CUTOFF -> prints the ray-tracing seconds
  vdb_render "$smoke" "$1" -res "${n}x$n" -cpus 2 -step "$3" -shadowstep "$2" -cutoff "$4" -gain 0 \
    -absorb "$sa,$sa,$sa" -scatter "$ss,$ss,$ss" -light 0.3,0.3,0,1,1,1 -compression none \
    -translate "$(camfield "$cam" eye)" -lookat "$(camfield "$cam" target)" -up "$(camfield "$cam" up)" \
    -fov "$(camfield "$cam" fov)" -v >"$work/vdb.log" 2>&1
  awk '/ray-tracing/ { f = 1; next } f && /completed in/ { for (i = 1; i <= NF; i++) if ($i == "in") print $(i + 1); exit }' "$work/vdb.log"
}
ref_s=$(vdb "$work/ref.exr" 0.25 0.25 0)
def_s=$(vdb "$work/vdb3.exr" 3 1 0.005)
one_s=$(vdb "$work/vdb1.exr" 1 1 0.005)
err() { "$diff" "$work/ref.exr" "$1" | python3 -c "import json,sys; j=json.load(sys.stdin); print('%.4f %.3f' % (j['relative_rmse'], j['sum_ratio_rgb'][0]))"; }

printf "| renderer | settings | time (s) | vs the reference: relative RMSE, sum ratio | time ratio to svi |\n|---|---|---|---|---|\n"
read -r e r <<<"$(err "$work/svi.exr")"
svi_total=$(awk -v a="$build_s" -v b="$update" -v c="$frame" 'BEGIN { printf "%.2f", a + b + c }')
printf "| svi pwi | segment 8, step 0.5; pool %.2f s + update %.2f s + frame %.2f s (process %s s) | %s | %s, %s | 1 |\n" \
  "$build_s" "$update" "$frame" "$svi_wall" "$svi_total" "$e" "$r"
for row in "vdb_render|shadow step 3, cutoff 0.005 (its defaults)|$def_s|vdb3" "vdb_render|shadow step 1, cutoff 0.005|$one_s|vdb1" \
  "vdb_render (reference)|step 0.25, shadow step 0.25, cutoff 0|$ref_s|ref"; do
  IFS='|' read -r who how secs img <<<"$row"
  read -r e r <<<"$(err "$work/$img.exr")"
  printf "| %s | %s | %s | %s, %s | %s |\n" "$who" "$how" "$secs" "$e" "$r" \
    "$(awk -v a="$secs" -v b="$svi_total" 'BEGIN { printf "%.2f", a / b }')"
done
