#!/usr/bin/env bash
# Conversion throughput against the time to merely read the same file.
#
#   bench/convert-throughput.sh [BUILD_DIR] [WORK_DIR]
#
# For a 256^3 phantom (16 MiB) and a 1640^3 sparse scene (4.1 GiB) written
# as raw u8, it measures, side by side in one run:
#   read     cat FILE > /dev/null
#   convert  svi convert FILE store.vdb --memory 512M
# each once with a cold page cache (when this user may drop caches) and once
# hot, and prints MB/s of source data and peak resident memory of convert.
set -euo pipefail
build=${1:-build}
work=${2:-$(mktemp -d)}
svi="$build/tools/svi"
mkdir -p "$work"

can_drop=0
if [ -w /proc/sys/vm/drop_caches ]; then can_drop=1; fi
drop() { if [ "$can_drop" = 1 ]; then sync; echo 3 > /proc/sys/vm/drop_caches; fi; }
now() { date +%s.%N; }
mbps() { awk -v b="$1" -v t="$2" 'BEGIN { printf "%.0f", b / 1e6 / t }'; }

run_case() {
  local name=$1 scene=$2 size=$3
  local raw="$work/$name.raw" store="$work/$name.vdb"
  [ -f "$raw" ] || "$svi" generate "$scene" "$raw" --size "$size" >/dev/null 2>&1
  local bytes; bytes=$(stat -c %s "$raw")
  for cache in cold hot; do
    if [ "$cache" = cold ]; then [ "$can_drop" = 1 ] || continue; drop; else cat "$raw" >/dev/null; fi
    local t0 t1 t2 t3
    t0=$(now); cat "$raw" >/dev/null; t1=$(now)
    if [ "$cache" = cold ]; then drop; fi
    t2=$(now)
    /usr/bin/time -f "%M" -o "$work/rss" "$svi" convert "$raw" "$store" --dims "$size,$size,$size" --type u8 --memory 512M >/dev/null 2>&1
    t3=$(now)
    local tr tc; tr=$(awk -v a="$t0" -v b="$t1" 'BEGIN{print b-a}'); tc=$(awk -v a="$t2" -v b="$t3" 'BEGIN{print b-a}')
    printf "%-14s %-5s %10.1f MB  read %7s MB/s (%6.2f s)  convert %6s MB/s (%6.2f s)  ratio %5.1fx  convert peak RSS %s MiB\n" \
      "$name" "$cache" "$(awk -v b="$bytes" 'BEGIN{print b/1e6}')" "$(mbps "$bytes" "$tr")" "$tr" \
      "$(mbps "$bytes" "$tc")" "$tc" "$(awk -v a="$tc" -v b="$tr" 'BEGIN{print a/b}')" "$(( $(cat "$work/rss") / 1024 ))"
  done
}

echo "machine: $(nproc) cores, $(awk '/MemTotal/ {printf "%.0f GiB", $2/1048576}' /proc/meminfo); work dir $work"
run_case phantom-256 phantom 256
run_case sparse-1640 sparse 1640
