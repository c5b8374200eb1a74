#!/usr/bin/env python3
"""Scan orientation, shown: one scan rendered as acquired, stored flipped, and
stored oblique, under one world camera.

    PYTHONPATH=build/python python3 bench/orientation-views.py build OUT_DIR

From ../shared/data/opensci/engine.nii.gz (u8, 256x256x128, RAS, identity
axes) it writes two more files of the same object:
  flipped.nhdr  the voxels reversed along x, `space directions` (-1,0,0) ...
                and `space origin` moved so each voxel keeps its world place
  oblique.nii   the voxels as acquired, with an sform turned 30 deg about z
                and 20 deg about x around the volume's centre
converts all three, renders each with phong from the same world eye, and
prints how far the flipped render is from the acquired one (it must be the
same image) and writes OUT_DIR/orientation.png (a contact sheet).
"""
import gzip, math, os, struct, subprocess, sys
import numpy as np
import svi

build, out = sys.argv[1], sys.argv[2]
os.makedirs(out, exist_ok=True)
here = os.path.dirname(os.path.abspath(__file__))
src = os.path.join(here, "..", "..", "shared", "data", "opensci", "engine.nii.gz")
exe = os.path.join(build, "tools", "svi")

raw = gzip.open(src, "rb").read()
dims = struct.unpack_from("<8h", raw, 40)[1:4]
datatype = struct.unpack_from("<h", raw, 70)[0]
vox_offset = int(struct.unpack_from("<f", raw, 108)[0])
assert datatype == 2, "engine.nii.gz is u8"
vol = np.frombuffer(raw, np.uint8, count=dims[0] * dims[1] * dims[2], offset=vox_offset).reshape(dims[2], dims[1], dims[0])
origin = np.array([-127.0, -127.0, -64.0])  # engine.nii.gz's sform offsets (svi info)

# Flipped along x: voxel i' holds the original's i = X-1-i', at world x = origin + i.
flipped = vol[:, :, ::-1]
with open(os.path.join(out, "flipped.raw"), "wb") as f:
    f.write(np.ascontiguousarray(flipped).tobytes())
fo = origin + np.array([dims[0] - 1, 0, 0])
with open(os.path.join(out, "flipped.nhdr"), "w") as f:
    f.write("NRRD0004\ntype: uint8\ndimension: 3\nsizes: %d %d %d\nencoding: raw\nendian: little\n"
            "space: right-anterior-superior\nspace directions: (-1,0,0) (0,1,0) (0,0,1)\n"
            "space origin: (%g,%g,%g)\ndata file: flipped.raw\n" % (dims[0], dims[1], dims[2], *fo))

# Oblique: the same voxels, index axes turned about the volume's centre.
def rot(axis, deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    if axis == "z":
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
R = rot("x", 20) @ rot("z", 30)
centre_idx = (np.array(dims) - 1) / 2.0
centre = origin + centre_idx
oo = centre - R @ centre_idx
hdr = bytearray(348)
struct.pack_into("<i", hdr, 0, 348)
struct.pack_into("<8h", hdr, 40, 3, dims[0], dims[1], dims[2], 1, 1, 1, 1)
struct.pack_into("<hh", hdr, 70, 2, 8)          # datatype u8, bitpix
struct.pack_into("<8f", hdr, 76, 1, 1, 1, 1, 1, 1, 1, 1)
struct.pack_into("<f", hdr, 108, 352.0)         # vox_offset
struct.pack_into("<f", hdr, 112, 1.0)           # scl_slope
struct.pack_into("<B", hdr, 123, 10)            # xyzt_units: mm, s
struct.pack_into("<hh", hdr, 252, 0, 1)         # qform_code 0, sform_code 1 (scanner)
for r in range(3):
    struct.pack_into("<4f", hdr, 280 + 16 * r, *R[r], oo[r])
hdr[344:348] = b"n+1\0"
with open(os.path.join(out, "oblique.nii"), "wb") as f:
    f.write(bytes(hdr) + b"\0\0\0\0" + vol.tobytes())

target = centre + 0.5  # world centre of the voxels' cells
view = np.array([0.55, 0.4, 1.0]); view /= np.linalg.norm(view)
eye = target + 520 * view
cam = ["--eye", ",".join("%g" % v for v in eye), "--target", ",".join("%g" % v for v in target)]
images = {}
for name, path in [("acquired", src), ("flipped NRRD", os.path.join(out, "flipped.nhdr")),
                   ("oblique NIfTI", os.path.join(out, "oblique.nii"))]:
    key = name.split()[0]
    store = os.path.join(out, key + ".vdb")
    subprocess.run([exe, "convert", path, store], check=True, stdout=subprocess.DEVNULL)
    for ext in ("png", "exr"):
        subprocess.run([exe, "render", store, "-o", os.path.join(out, key + "." + ext), "--size", "384x384",
                        "--technique", "phong"] + cam, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    images[name] = svi.read_exr(os.path.join(out, key + ".exr"))[0]
d = np.abs(images["acquired"] - images["flipped NRRD"])
print("flipped NRRD against acquired: max abs %.3g, mean abs %.3g over RGBA" % (d.max(), d.mean()))
d = np.abs(images["acquired"] - images["oblique NIfTI"])
print("oblique NIfTI against acquired: mean abs %.3g (it must differ: the object is turned)" % d.mean())
sheet = os.path.join(build, "bench", "svi_contact_sheet")
subprocess.run([sheet, os.path.join(out, "orientation.png"), "3", "--tile", "384"] +
               ["%s=%s" % (n, os.path.join(out, n.split()[0] + ".png")) for n in images], check=True)
print("wrote", os.path.join(out, "orientation.png"))
