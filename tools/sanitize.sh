#!/usr/bin/env bash
# Builds the sparse layer and its tests with AddressSanitizer and UBSan and
# runs the importer, malformed-input and store tests under them. Opt-in
# (a second full build): bash tools/sanitize.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DSVI_SANITIZE=ON -DSVI_BUILD_BENCHMARKS=OFF
cmake --build build-asan -j"$(nproc)" --target svi_sparse_tests svi
# Leaks are checked, less one known leak inside OpenVDB (tools/lsan.supp).
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
export LSAN_OPTIONS=suppressions=$PWD/tools/lsan.supp
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
build-asan/tests/svi_sparse_tests --gtest_filter='Malformed*:Import*:Store*:*SharedData*'
