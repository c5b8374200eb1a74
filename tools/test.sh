#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds svi and runs the test suite.
# Heavy, opt-in tests carry the ctest label "heavy" and are excluded here;
# run them with: ctest --test-dir build -L heavy
# tools/setup.sh installs lavapipe and the validation layer, so here a GPU test
# that finds no Vulkan device or no layer fails instead of skipping
# (SVI_REQUIRE_VULKAN; elsewhere such tests skip and print why).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
export SVI_REQUIRE_VULKAN=1
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j"$(nproc)"
ctest --test-dir build --output-on-failure -j"$(nproc)" -LE heavy
