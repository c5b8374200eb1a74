#!/usr/bin/env python3
"""A DICOM series and a TIFF stack, converted and rendered.

    PYTHONPATH=build/python python3 bench/format-views.py build OUT_DIR

- DICOM: ../shared/data/tcia_dicom_stack/ (three MR slices of one series),
  converted from the folder, rendered face on (ea).
- TIFF: the engine CT (../shared/data/opensci/engine.nii.gz) written here as
  a multi-page 8-bit TIFF (one page per z-slice, uncompressed, little-endian,
  baseline tags only), converted and rendered (phong); the store's voxels
  must equal the NIfTI's.
Writes OUT_DIR/formats.png (a contact sheet).
"""
import gzip, os, struct, subprocess, sys
import numpy as np
import svi

build, out = sys.argv[1], sys.argv[2]
os.makedirs(out, exist_ok=True)
data = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data")
exe = os.path.join(build, "tools", "svi")

def write_tiff(path, vol):
    """vol: (z, y, x) uint8. One IFD per page: width, length, 8 bits, no
    compression, min-is-black, one strip."""
    z, h, w = vol.shape
    entries = 9
    ifd_bytes = 2 + 12 * entries + 4
    f = bytearray(b"II*\0" + struct.pack("<I", 8))
    for k in range(z):
        ifd_at = len(f)
        data_at = ifd_at + ifd_bytes
        nxt = data_at + w * h if k + 1 < z else 0
        tags = [(256, 4, w), (257, 4, h), (258, 3, 8), (259, 3, 1), (262, 3, 1), (273, 4, data_at),
                (277, 3, 1), (278, 4, h), (279, 4, w * h)]
        f += struct.pack("<H", entries)
        for tag, typ, val in tags:
            f += struct.pack("<HHI", tag, typ, 1) + (struct.pack("<HH", val, 0) if typ == 3 else struct.pack("<I", val))
        f += struct.pack("<I", nxt)
        f += vol[k].tobytes()
    open(path, "wb").write(bytes(f))

raw = gzip.open(os.path.join(data, "opensci", "engine.nii.gz"), "rb").read()
dims = struct.unpack_from("<8h", raw, 40)[1:4]
off = int(struct.unpack_from("<f", raw, 108)[0])
vol = np.frombuffer(raw, np.uint8, count=dims[0] * dims[1] * dims[2], offset=off).reshape(dims[2], dims[1], dims[0])
write_tiff(os.path.join(out, "engine.tif"), vol)

def run(*args):
    subprocess.run([exe, *args], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

run("convert", os.path.join(data, "tcia_dicom_stack"), os.path.join(out, "dicom.vdb"))
run("convert", os.path.join(out, "engine.tif"), os.path.join(out, "tiff.vdb"))
tiff = svi.Store(os.path.join(out, "tiff.vdb"))
same = np.array_equal(tiff.read(0, (0, 0, 0), tuple(dims)), vol)
print("TIFF store voxels equal the NIfTI's:", same)
d = svi.Store(os.path.join(out, "dicom.vdb"))
print("DICOM store: dims", d.dims, "spacing", d.spacing, "dtype", d.dtype)
run("render", os.path.join(out, "dicom.vdb"), "-o", os.path.join(out, "dicom.png"), "--size", "384x384",
    "--technique", "ea", "--view", "0,0,1", "--zoom", "3")
run("render", os.path.join(out, "tiff.vdb"), "-o", os.path.join(out, "tiff.png"), "--size", "384x384")
subprocess.run([os.path.join(build, "bench", "svi_contact_sheet"), os.path.join(out, "formats.png"), "2", "--tile", "384",
                "DICOM series (tcia, 3 MR slices)=" + os.path.join(out, "dicom.png"),
                "TIFF stack (engine, 128 pages)=" + os.path.join(out, "tiff.png")], check=True)
print("wrote", os.path.join(out, "formats.png"))
sys.exit(0 if same else 1)
