#!/usr/bin/env bash
# Ray-caster scaling (not a test): frame time against image size and volume
# size, for ea and phong.
#
#   bench/scaling.sh [BUILD_DIR] [OUT.png]
#
# The phantom (`svi generate phantom`) at 128^3, 256^3 and 512^3, the
# `phantom` preset, the default camera, step 0.5, at 256^2, 512^2 and
# 1024^2: `svi render --repeat 2 --stats`, the faster frame, on lavapipe
# with LP_NUM_THREADS=2. Prints one row per render (frame time, samples
# taken, samples per second) and charts frame time against samples taken
# (log-log: time that grows with the samples lies on a line of slope 1).
# Run from the repository root.
set -euo pipefail
build=${1:-build}
chart=${2:-docs/images/scaling.png}
svi="$build/tools/svi"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export LP_NUM_THREADS=2
json() { python3 -c "import json,sys; j=json.load(open(sys.argv[1])); print(j$2)" "$1"; }

echo "machine: $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')), LP_NUM_THREADS=$LP_NUM_THREADS; load average $(cut -d' ' -f1-3 /proc/loadavg)"
printf "%-8s %-6s %-10s %10s %12s %10s %10s\n" volume tech size "frame s" samples "Msamp/s" "ns/sample"
: >"$work/points"
for v in 128 256 512; do
  "$svi" generate phantom "$work/p$v.vdb" --size "$v" >/dev/null 2>&1
  for t in ea phong; do
    for n in 256 512 1024; do
      "$svi" render "$work/p$v.vdb" --tf phantom --technique "$t" --size "${n}x$n" --repeat 2 -o "$work/o.png" \
        --stats "$work/s.json" 2>"$work/log" || { cat "$work/log" >&2; exit 1; }
      secs=$(json "$work/s.json" "['frame_seconds_min']")
      samples=$(json "$work/s.json" "['samples_taken']")
      printf "%-8s %-6s %-10s %10.3f %12d %10.2f %10.1f\n" "${v}^3" "$t" "${n}x$n" "$secs" "$samples" \
        "$(awk -v a="$samples" -v b="$secs" 'BEGIN { print a / b / 1e6 }')" \
        "$(awk -v a="$samples" -v b="$secs" 'BEGIN { print b / a * 1e9 }')"
      echo "$t-$v^3 $samples $secs" >>"$work/points"
    done
  done
done
"$build/bench/svi_chart" "$chart" "frame time against samples taken" "samples taken" "frame seconds" \
  "phantom 128^3 to 512^3 at 256^2 to 1024^2, lavapipe, 2 threads" "lines: 256^2, 512^2, 1024^2 of one volume" \
  <"$work/points"
echo "chart: $chart"
