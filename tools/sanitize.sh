#!/usr/bin/env bash
# Builds the sparse layer and its tests with AddressSanitizer and UBSan and
# runs the importer, malformed-input and store tests under them. Opt-in
# (a second full build): bash tools/sanitize.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DSVI_SANITIZE=ON -DSVI_BUILD_BENCHMARKS=OFF
cmake --build build-asan -j"$(nproc)" --target svi_sparse_tests svi
# OpenVDB's type registries live until exit by design; leak reports about
# them would drown real ones, so leaks are not checked here.
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
build-asan/tests/svi_sparse_tests --gtest_filter='Malformed*:Import*:Store*:*SharedData*'
