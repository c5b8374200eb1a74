#!/usr/bin/env bash
# Builds the libFuzzer harnesses of fuzz/ with clang (ASan + UBSan) in
# build-fuzz/ and runs each for SVI_FUZZ_SECONDS (default 600) on one core,
# one after the other. Not part of the test run; docs/testing.md, "Fuzzing".
#
#   bash tools/fuzz.sh                 # every harness
#   SVI_FUZZ_SECONDS=60 bash tools/fuzz.sh nrrd store
#
# Each harness grows a scratch corpus in build-fuzz/corpus/<harness>, seeded
# from fuzz/corpus/<harness>; crash, timeout and out-of-memory inputs land
# in build-fuzz/artifacts/<harness>/. A finding is fixed in the code and its
# input copied to fuzz/corpus/<harness>/regression-<what>, where the
# default build's ctest (label fuzz) replays it.
set -euo pipefail
cd "$(dirname "$0")/.."

SECONDS_EACH=${SVI_FUZZ_SECONDS:-600}
BUILD=build-fuzz
HARNESSES=("$@")
[ ${#HARNESSES[@]} -gt 0 ] || HARNESSES=(nrrd metaimage nifti vdb store)

if [ ! -f "$BUILD/CMakeCache.txt" ]; then
  cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
    -DSVI_FUZZ=ON -DSVI_BUILD_TESTS=OFF -DSVI_BUILD_BENCHMARKS=OFF
fi
targets=()
for h in "${HARNESSES[@]}"; do targets+=("fuzz_$h"); done
cmake --build "$BUILD" -j1 --target "${targets[@]}"

# Leaks inside OpenVDB when a damaged grid makes its reader throw (fuzz/lsan.supp).
export LSAN_OPTIONS=suppressions=$PWD/fuzz/lsan.supp

summary=()
for h in "${HARNESSES[@]}"; do
  corpus="$BUILD/corpus/$h" artifacts="$BUILD/artifacts/$h"
  mkdir -p "$corpus" "$artifacts"
  # Seeds and regression inputs; not those of OpenVDB's own faults, which
  # the sanitizers would report again at the start of every job.
  find fuzz/corpus/"$h" -type f ! -name 'regression-openvdb-*' -exec cp -n {} "$corpus"/ \;
  log="$BUILD/fuzz-$h.log"
  echo "== fuzz_$h: ${SECONDS_EACH} s, log $log"
  # -fork=1 with -ignore_*: one child process (one core) that keeps going
  # after a finding, so a run lasts its whole time and reports every crash.
  start_cpu=$(awk '{print $14 + $15 + $16 + $17}' /proc/$$/stat)
  set +e
  # fuzz_vdb without leak checks: OpenVDB leaks a node on most damaged grids
  # (fuzz/lsan.supp), and the check each such input triggers took 90 % of
  # the run (10 executions a second instead of 70 and more).
  extra=()
  [ "$h" = vdb ] && extra=(-detect_leaks=0)
  "$BUILD/fuzz/fuzz_$h" "$corpus" -max_total_time="$SECONDS_EACH" -timeout=10 -rss_limit_mb=2048 \
    -fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1 "${extra[@]}" \
    -artifact_prefix="$artifacts/" -print_final_stats=1 >"$log" 2>&1
  rc=$?
  set -e
  ticks=$(getconf CLK_TCK)
  cpu=$(awk -v s="$start_cpu" -v t="$ticks" '{printf "%.0f", ($14 + $15 + $16 + $17 - s) / t}' /proc/$$/stat)
  # Fork mode's status lines: "#EXECS: cov: ... oom/timeout/crash: O/T/C ...".
  last=$(grep -E '^#[0-9]+:' "$log" | tail -1 || true)
  execs=$(sed -E 's/^#([0-9]+):.*/\1/' <<<"$last")
  findings=$(sed -nE 's#.*oom/timeout/crash: ([0-9]+/[0-9]+/[0-9]+).*#\1#p' <<<"$last")
  artifacts_found=$(find "$artifacts" -type f | wc -l)
  summary+=("fuzz_$h: exit $rc, ${cpu} CPU-s, ${execs:-?} executions, oom/timeout/crash ${findings:-?}, ${artifacts_found} inputs in $artifacts")
done

echo
echo "== summary"
printf '%s\n' "${summary[@]}"
