#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds svi and runs the main job on the
# built-in default scene: the "phantom" head, written as raw voxels, converted
# into a brick store, and described.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j"$(nproc)" --target svi
mkdir -p out
build/tools/svi generate phantom out/phantom.raw --size 128
build/tools/svi convert out/phantom.raw out/phantom.vdb --dims 128,128,128 --type u8
build/tools/svi info out/phantom.vdb
