#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds svi and runs the main job on the
# built-in default scene: `svi render` with no store generates the phantom
# head, converts it into a brick store and renders it to out/default.png.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j"$(nproc)" --target svi
mkdir -p out
build/tools/svi render -o out/default.png --stats out/default-stats.json
echo "rendered out/default.png (what it did: out/default-stats.json)"
