#!/usr/bin/env bash
# Conversion throughput side by side with the compressors a user would
# otherwise run on the same file, and with merely reading it.
#
#   bench/convert-throughput.sh [BUILD_DIR] [WORK_DIR] [RUNS]
#
# Inputs (raw u8, page cache hot: each file is read once before timing):
#   phantom-4GiB  1024x1024x4096: the 1024^3 phantom stacked four times
#   lidc2         ../shared/data/vtkjs_lidc2 decompressed (256x256x133), if present
# Per input and tool, RUNS runs (default 3), interleaved; it prints the best
# and the median MB/s of source bytes, the output size and peak RSS:
#   cat      cat FILE > /dev/null
#   zstd     zstd -1 -T2
#   lz4      lz4 -1
#   svi      svi convert FILE store.vdb --memory 512M
# and svi's rate over zstd's (best against best, median against median).
set -euo pipefail
build=${1:-build}
work=${2:-$(mktemp -d)}
runs=${3:-3}
svi="$(cd "$build" && pwd)/tools/svi"
here=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$work"
for t in zstd lz4; do command -v $t >/dev/null || { echo "needs $t (apt-get install $t)"; exit 2; }; done

now() { date +%s.%N; }

# run TOOL FILE DIMS: one timed run; prints "seconds output_bytes peak_kib"
run() {
  local tool=$1 file=$2 dims=$3 out="$work/out" t0 t1
  # The last run's output is deleted and synced before the clock starts: on
  # a file system mounted with discard, freeing its blocks otherwise lands
  # in the next journal commit, which svi's fsync waits for (and no other
  # tool here syncs).
  rm -f "$out"
  sync
  t0=$(now)
  case $tool in
    cat)  /usr/bin/time -f "%M" -o "$work/rss" cat "$file" > /dev/null; : > "$out" ;;
    zstd) /usr/bin/time -f "%M" -o "$work/rss" zstd -1 -T2 -q -f "$file" -o "$out" ;;
    lz4)  /usr/bin/time -f "%M" -o "$work/rss" lz4 -1 -q -f "$file" "$out" ;;
    svi)  /usr/bin/time -f "%M" -o "$work/rss" "$svi" convert "$file" "$out" --format raw --dims "$dims" --type u8 \
            --memory 512M > /dev/null 2>&1 ;;
  esac
  t1=$(now)
  echo "$(awk -v a="$t0" -v b="$t1" 'BEGIN{print b-a}') $(stat -c %s "$out") $(tail -1 "$work/rss")"
}

bench_case() {
  local name=$1 file=$2 dims=$3 bytes
  bytes=$(stat -c %s "$file")
  cat "$file" > /dev/null
  declare -A times sizes rss
  for ((r = 0; r < runs; r++)); do
    for tool in cat zstd lz4 svi; do
      read -r s o m < <(run $tool "$file" "$dims")
      times[$tool]+="$s "; sizes[$tool]=$o; rss[$tool]=$m
    done
  done
  printf "\n%s: %s u8, %.1f MB, %d runs each, hot page cache\n" "$name" "$dims" "$(awk -v b="$bytes" 'BEGIN{print b/1e6}')" "$runs"
  printf "%-6s %12s %12s %14s %14s\n" tool "best MB/s" "median MB/s" "output MB" "peak RSS MiB"
  local best_zstd med_zstd
  for tool in cat zstd lz4 svi; do
    read -r best med < <(echo "${times[$tool]}" | tr ' ' '\n' | grep . | sort -g | awk -v b="$bytes" \
      '{t[NR]=$1} END {printf "%.0f %.0f\n", b/1e6/t[1], b/1e6/t[int((NR+1)/2)]}')
    [ "$tool" = zstd ] && { best_zstd=$best; med_zstd=$med; }
    printf "%-6s %12s %12s %14.1f %14d\n" $tool "$best" "$med" "$(awk -v o="${sizes[$tool]}" 'BEGIN{print o/1e6}')" \
      $(( ${rss[$tool]} / 1024 ))
    [ "$tool" = svi ] && printf "svi / zstd -1 -T2: %.2fx (best), %.2fx (median)\n" \
      "$(awk -v a="$best" -v b="$best_zstd" 'BEGIN{print a/b}')" "$(awk -v a="$med" -v b="$med_zstd" 'BEGIN{print a/b}')"
  done
}

echo "machine: $(nproc) cores, $(awk '/MemTotal/ {printf "%.0f GiB", $2/1048576}' /proc/meminfo), $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs); work dir $work"
echo "svi $(git -C "$here" rev-parse --short HEAD 2>/dev/null || echo '?'), $(zstd --version | head -1), $(lz4 --version 2>&1 | head -1)"

big="$work/phantom-4GiB.raw"
if [ ! -f "$big" ]; then
  "$svi" generate phantom "$work/p1024.raw" --size 1024 > /dev/null
  cat "$work/p1024.raw" "$work/p1024.raw" "$work/p1024.raw" "$work/p1024.raw" > "$big"
  rm "$work/p1024.raw"
fi
bench_case phantom-4GiB "$big" 1024,1024,4096

lidc="$here/../shared/data/vtkjs_lidc2/LIDC2_256x256x133_uint8.raw.gz"
if [ -f "$lidc" ]; then
  gzip -dc "$lidc" > "$work/lidc2.raw"
  bench_case lidc2 "$work/lidc2.raw" 256,256,133
else
  echo "lidc2: skipped (../shared/data/vtkjs_lidc2 absent)"
fi
