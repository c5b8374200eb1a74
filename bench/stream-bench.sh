#!/usr/bin/env bash
# Streaming under a memory budget (issue 4, docs/streaming.md).
#
#   bench/stream-bench.sh [BUILD_DIR] [SIZE]
#
# Generates the phantom at SIZE^3 u8 (default 512), then renders it with
# `svi render --memory` at budgets of 1x, 1/4 and 1/16 of its level-0 data
# plus what the rest of the ledger needs (page tables, caches, frame), and
# prints per budget: time to the first complete image and to convergence,
# frames, bytes read from the file (chunk bodies checked) and decoded, the
# resulting I/O rate, ledger peak, peak RSS and the quality reached; beside
# them the sequential read rate of the same file (`cat store.vdb >
# /dev/null`; warm page cache unless caches were dropped, which needs root).
# The fixed overhead (Vulkan, lavapipe, its JIT, the binary) is measured on a
# 16^3 store with the same image size and printed first.
# Needs python3 to read the --stats JSON.
set -euo pipefail
build=${1:-build}
size=${2:-512}
svi="$build/tools/svi"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
img=256x256
common=(--tf ct-soft --technique ea --size "$img")

"$svi" generate phantom "$work/tiny.vdb" --size 16 >/dev/null 2>&1
"$svi" generate phantom "$work/store.vdb" --size "$size" >/dev/null 2>&1
"$svi" render "$work/tiny.vdb" -o "$work/tiny.png" "${common[@]}" --memory 16M --stats "$work/tiny.json" >/dev/null 2>&1

t0=$(date +%s.%N)
cat "$work/store.vdb" > /dev/null
t1=$(date +%s.%N)
file_bytes=$(stat -c %s "$work/store.vdb")
python3 - "$file_bytes" "$t0" "$t1" "$work/tiny.json" <<'PY'
import json, sys
b, t0, t1 = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
tiny = json.load(open(sys.argv[4]))
print(f"store file {b/2**20:.1f} MiB; cat: {b/2**20/max(t1-t0,1e-9):.0f} MiB/s")
print(f"fixed overhead (16^3 store, same image): peak RSS {tiny['memory']['peak_rss_bytes']/2**20:.1f} MiB")
PY

data=$(( size * size * size ))
extra=$(( 16 << 20 ))  # page tables, reader and host caches, frame: beyond the atlas
# frames_s: the ray-cast dispatches; rest_s = conv_s - frames_s: loading
# (read, decode, assemble, upload), level selection and the pipeline's JIT
# compile; MiB/s: file bytes over conv_s, dec_MiB/s: decoded bytes over rest_s.
printf "%-8s %8s %8s %7s %9s %7s %9s %10s %7s %10s %10s %9s  %s\n" budget first_s conv_s frames frames_s rest_s file_MiB decod_MiB MiB/s dec_MiB/s ledger_MiB rss_MiB quality
for div in 1 4 16; do
  mem=$(( data / div + extra ))
  "$svi" render "$work/store.vdb" -o "$work/o.png" "${common[@]}" --memory "$mem" --stats "$work/s.json" >/dev/null 2>&1
  python3 - "$work/s.json" "1/$div" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
br = j["bytes_read"]
io = (br["file_bytes"]) / 2**20 / max(j["total_seconds"], 1e-9)
q = ", ".join(f"{100*f:.0f}%@L{l}" for l, f in j["quality"]["fraction_of_visible_regions_per_level"].items())
fs = sum(j["frame_seconds_all"])
rest = max(j["total_seconds"] - fs, 1e-9)
print(f"{sys.argv[2]:<8} {j['first_frame_seconds']:8.2f} {j['total_seconds']:8.2f} {j['frames']:7d} {fs:9.2f} {rest:7.2f} "
      f"{br['file_bytes']/2**20:9.1f} {br['decoded_brick_bytes']/2**20:10.1f} {io:7.1f} {br['decoded_brick_bytes']/2**20/rest:10.1f} "
      f"{j['memory']['peak_accounted_bytes']/2**20:10.1f} {j['memory']['peak_rss_bytes']/2**20:9.1f}  {q}")
PY
done
