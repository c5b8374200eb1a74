#!/usr/bin/env python3
"""svi export, opened by the tools it is for: pyopenvdb reads the grid
"density" with the voxels of the raw export of the same level, and
vdb_render renders it to an image that is not empty.

    export_to_other_tools.py SVI_BINARY
"""
import os, subprocess, sys, tempfile

import numpy as np
import pyopenvdb


def run(*args):
    r = subprocess.run(list(args), capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(args)} failed ({r.returncode}):\n{r.stdout}{r.stderr}")
    return r.stdout


def main():
    svi = sys.argv[1]
    with tempfile.TemporaryDirectory() as d:
        store, grid, raw = (os.path.join(d, n) for n in ("s.vdb", "d.vdb", "d.raw"))
        run(svi, "generate", "phantom", store, "--size", "48")
        for level, n in ((0, 48), (1, 24)):
            run(svi, "export", store, grid, "--normalize", "--level", str(level))
            run(svi, "export", store, raw, "--normalize", "--level", str(level))
            g = pyopenvdb.read(grid, "density")
            assert isinstance(g, pyopenvdb.FloatGrid), type(g)
            got = np.zeros((n, n, n), np.float32)  # indexed [x, y, z]
            g.copyToArray(got, ijk=(0, 0, 0))
            want = np.fromfile(raw, np.float32).reshape(n, n, n).transpose(2, 1, 0)  # raw is z, y, x
            assert np.array_equal(got, want), f"level {level}: pyopenvdb reads other voxels than the raw export"
            assert g.activeVoxelCount() == np.count_nonzero(want), "active voxels: those off the background"
            print(f"level {level}: pyopenvdb reads {g.activeVoxelCount()} active voxels, equal to the raw export")

        run(svi, "export", store, grid, "--normalize")
        image = os.path.join(d, "r.ppm")
        run("vdb_render", grid, image, "-res", "64x64", "-translate", "24,24,160", "-absorb", "0.5", "-cpus", "1")
        with open(image, "rb") as f:
            header = f.read(15).split()
            assert header[:4] == [b"P6", b"64", b"64", b"255"], header
        pixels = np.fromfile(image, np.uint8)[-64 * 64 * 3:].reshape(64, 64, 3)
        corner, centre = pixels[0, 0].astype(int), pixels[32, 32].astype(int)
        assert np.abs(corner - centre).sum() > 30, f"vdb_render's image shows no volume (corner {corner}, centre {centre})"
        print(f"vdb_render: centre pixel {centre.tolist()} against background {corner.tolist()}")


if __name__ == "__main__":
    main()
