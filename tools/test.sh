#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds svi and runs the test suite.
# Heavy, opt-in tests carry the ctest label "heavy" and are excluded here;
# run them with: ctest --test-dir build -L heavy
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j"$(nproc)"
ctest --test-dir build --output-on-failure -j"$(nproc)" -LE heavy
