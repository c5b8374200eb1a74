#!/usr/bin/env bash
# The stability sheet (docs/testing.md, "Stability"): one row per case of
# tests/stability/, one column per technique at its defaults (path: 64 spp,
# one scattering event), rendered from the tests' own scenes. A dark red
# tile is a technique that refuses the case.
#
#   bench/stability-sheet.sh [BUILD_DIR] [OUT.png]
#
# Prints the tests' figures too. Run from the repository root.
set -euo pipefail
build=${1:-build}
out=${2:-docs/images/stability.png}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export LP_NUM_THREADS=2
if ! SVI_STABILITY_IMAGES="$work" "$build/tests/svi_stability_tests" >"$work/log" 2>&1; then
  cat "$work/log"
  exit 1
fi
grep -E '^\[ (figures|sheet) \]' "$work/log"
tiles=()
for c in thin-wall noise light-inside spike-tf anisotropic step-1-64 opaque-tf one-voxel camera-inside extreme-values; do
  for t in ea phong lao pwi sh path; do tiles+=("$c $t=$work/$c-$t.png"); done
done
"$build/bench/svi_contact_sheet" "$out" 6 --tile 128 "${tiles[@]}"
echo "wrote $out"
