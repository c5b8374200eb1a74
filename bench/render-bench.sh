#!/usr/bin/env bash
# Render benchmark (not a test): svi render against OpenVDB's vdb_render.
#
#   bench/render-bench.sh [BUILD_DIR] [SIZES] [REPEAT]
#
# Scenes: the default scene (phantom 128^3, `phantom` preset, what `svi
# render` draws without arguments) and ../shared/data/opensci/engine.nii.gz
# (converted with `svi convert`, `ct-bone` preset). For each image size in
# SIZES (default "512 1024") it runs
#   svi render STORE --technique ea|phong --size NxN --repeat REPEAT --stats
# and phong with --phong-gradient voxel (row "phong-vox": the gradient cache,
# whose update time is the "update s" column, is built before the frames),
# and ea and phong again with --terminate-below 255/32768 (rows "ea-vtkT",
# "phong-vtkT"): the transmittance at which VTK's fixed-point mapper stops
# a ray (its 15-bit fixed point), where svi stops at 1e-4 by default
# on lavapipe with LP_NUM_THREADS=2, and reports the fastest of REPEAT frames
# (default 2; the first frame on a fresh device can carry one-off costs)
# with samples taken and samples per second; then
#   vdb_render FOG.vdb OUT.ppm -res NxN -cpus 2 -step 0.5 ...
# on the same data written as one FloatGrid fog volume by svi_store_to_fog
# (density = the transfer function's extinction per voxel, so absorb +
# scatter = 1 gives the same optical depth), with svi's default camera (eye,
# target, up, 30 degree field of view). vdb_render's time is its own
# ray-tracing time from -v, file reading excluded, the best of REPEAT runs.
# The ratio is vdb_render time / svi frame time (> 1: svi is faster).
#
# vdb_render is not the same algorithm: it is a CPU ray marcher with one
# shadow ray per sample (single scattering from one directional light, step
# 3 voxels), so it does more work per sample than ea and about as much as a
# shadowed phong; the comparison is "the same scene, the same image, each
# renderer's natural way", not per-sample cost.
#
# When VTK's Python module and xvfb-run are installed (apt-get install
# python3-vtk9 xvfb xauth; the README's commands do not need them), the same
# scene is drawn by bench/vtk_render.py with vtkFixedPointVolumeRayCastMapper
# (CPU, 2 threads) and vtkGPUVolumeRayCastMapper (OpenGL on Mesa's llvmpipe,
# LP_NUM_THREADS=2): the store's level 0 exported raw, the same transfer
# function's control points (svi_store_to_fog --tf-json), opacity per
# delta_ref, sample distance 0.5 delta_ref, svi's camera, unshaded for ea
# and shaded with svi's material and headlight for phong; the fastest of
# REPEAT renders after a first one. Each VTK time comes with the relative
# RMSE of its image against svi's (linear RGB over black). Run from the
# repository root.
set -euo pipefail
build=${1:-build}
sizes=${2:-"512 1024"}
repeat=${3:-2}
svi="$build/tools/svi"
tofog="$build/bench/svi_store_to_fog"
data=../shared/data
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export LP_NUM_THREADS=2
command -v vdb_render >/dev/null || { echo "render-bench.sh: vdb_render not found (apt-get install libopenvdb-tools)" >&2; exit 1; }

json() { python3 -c "import json,sys; j=json.load(open(sys.argv[1])); print(j$2)" "$1"; }
# "perspective eye=X,Y,Z target=X,Y,Z up=X,Y,Z fov=F" -> the value of one key
camfield() { tr ' ' '\n' <<<"$1" | sed -n "s/^$2=//p"; }

echo "machine: $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')), $(awk '/MemTotal/ {printf "%.0f GiB", $2/1048576}' /proc/meminfo); LP_NUM_THREADS=$LP_NUM_THREADS; load average $(cut -d' ' -f1-3 /proc/loadavg)"
echo "vdb_render: $(vdb_render -version 2>&1 | head -1)"
vtk=""
if command -v xvfb-run >/dev/null && /usr/bin/python3 -c 'import vtk' 2>/dev/null; then
  vtk=yes
  echo "VTK: $(/usr/bin/python3 -c 'import vtk; print(vtk.vtkVersion.GetVTKVersion())') (vtk_render.py under xvfb-run)"
else
  echo "render-bench.sh: VTK's Python module or xvfb-run absent, no VTK columns" >&2
fi
here=$(dirname "$0")

"$svi" generate phantom "$work/default.vdb" >/dev/null 2>&1
scenes=("default|$work/default.vdb|phantom")
if [ -f "$data/opensci/engine.nii.gz" ]; then
  "$svi" convert "$data/opensci/engine.nii.gz" "$work/engine.vdb" >/dev/null 2>&1
  scenes+=("engine|$work/engine.vdb|ct-bone")
else
  echo "render-bench.sh: $data/opensci/engine.nii.gz absent, default scene only" >&2
fi

printf "%-8s %-9s %-10s %10s %9s %12s %10s   %12s %8s   %18s %8s   %18s %8s\n" scene tech size "svi s" "update s" "samples" \
  "Msamp/s" "vdb_render s" "ratio" "vtk cpu s (rmse)" "ratio" "vtk gpu s (rmse)" "ratio"
for s in "${scenes[@]}"; do
  IFS='|' read -r name store tf <<<"$s"
  "$tofog" "$store" "$work/$name-fog.vdb" --tf "$tf" --tf-json "$work/$name-tf.json" >/dev/null
  if [ -n "$vtk" ]; then
    "$svi" export "$store" "$work/$name.raw" >/dev/null 2>&1
    "$svi" info "$store" --json >"$work/$name-info.json"
    geometry=$(/usr/bin/python3 -c "import json,sys; j=json.load(open(sys.argv[1])); c=lambda v: ','.join(str(x) for x in v); print(c(j['dims']), j['value_type'], c(j['spacing']), c(j['origin']))" "$work/$name-info.json")
  fi
  for n in $sizes; do
    vdb_best=""
    for t in ea phong phong-vox ea-vtkT phong-vtkT; do
      case $t in
        phong-vox) args=(--technique phong --phong-gradient voxel) ;;
        *-vtkT) args=(--technique "${t%-vtkT}" --terminate-below 0.007781982421875) ;;
        *) args=(--technique "$t") ;;
      esac
      "$svi" render "$store" -o "$work/out.png" --tf "$tf" "${args[@]}" --size "${n}x$n" --repeat "$repeat" \
        --stats "$work/stats.json" 2>"$work/log" || { cat "$work/log" >&2; exit 1; }
      secs=$(json "$work/stats.json" "['frame_seconds_min']")
      update=$(json "$work/stats.json" "['cache']['update_seconds']")
      samples=$(json "$work/stats.json" "['samples_taken']")
      cam=$(json "$work/stats.json" "['camera']")
      if [ -z "$vdb_best" ]; then
        for _ in $(seq "$repeat"); do
          vdb_render "$work/$name-fog.vdb" "$work/vdb.ppm" -res "${n}x$n" -cpus 2 -step 0.5 \
            -translate "$(camfield "$cam" eye)" -lookat "$(camfield "$cam" target)" -up "$(camfield "$cam" up)" \
            -fov "$(camfield "$cam" fov)" -absorb 0.1,0.1,0.1 -scatter 0.9,0.9,0.9 -v >"$work/vdb.log" 2>&1
          # -v prints "ray-tracing density..." then "...completed in T sec".
          v=$(awk '/ray-tracing/ { f = 1; next } f && /completed in/ { for (i = 1; i <= NF; i++) if ($i == "in") print $(i + 1); exit }' "$work/vdb.log")
          [ -n "$v" ] || { cat "$work/vdb.log" >&2; echo "render-bench.sh: no timing in vdb_render -v output" >&2; exit 1; }
          vdb_best=$(awk -v a="$v" -v b="$vdb_best" 'BEGIN { print (b == "" || a < b) ? a : b }')
        done
      fi
      vtkcols=()
      for mapper in fixed gpu; do
        if [ -z "$vtk" ]; then vtkcols+=("-" "-"); continue; fi
        read -r dims vtype spacing origin <<<"$geometry"
        LP_NUM_THREADS=2 xvfb-run -a /usr/bin/python3 "$here/vtk_render.py" "$work/$name.raw" "$dims" "$vtype" "$spacing" \
          "$origin" "$work/$name-tf.json" "$cam" "$n" "$mapper" "$([ "${t%-vtkT}" = ea ] && echo 0 || echo 1)" "$repeat" \
          "$work/vtk.png" "$work/out.png" >"$work/vtk.log" 2>&1 || { cat "$work/vtk.log" >&2; exit 1; }
        vs=$(awk '/^seconds/ { print $2 }' "$work/vtk.log")
        ve=$(awk '/^relative_rmse/ { print $2 }' "$work/vtk.log")
        vtkcols+=("$(printf "%.3f (%.3f)" "$vs" "$ve")" "$(awk -v a="$vs" -v b="$secs" 'BEGIN { printf "%.2f", a / b }')")
      done
      printf "%-8s %-9s %-10s %10.3f %9.3f %12d %10.2f   %12.3f %8.2f   %18s %8s   %18s %8s\n" "$name" "$t" "${n}x$n" "$secs" \
        "$update" "$samples" "$(awk -v a="$samples" -v b="$secs" 'BEGIN { print a / b / 1e6 }')" "$vdb_best" \
        "$(awk -v a="$vdb_best" -v b="$secs" 'BEGIN { print a / b }')" "${vtkcols[@]}"
    done
  done
done
