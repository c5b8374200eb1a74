"""Tests of the Python module svi (docs/python.md).

Every store here is written by svi.convert from a raw volume made with
numpy, so each read can be checked voxel for voxel against the source.
Run under ctest (label python) with PYTHONPATH at the module's build folder;
SVI_EXE names the svi command for the comparison with `svi render`.
"""
import json
import os
import shutil
import subprocess
import sys
import textwrap
import zlib

import numpy as np
import pytest

import svi

# Odd sizes on purpose: partial bricks at every far border, odd last voxels
# in the pyramid.
DIMS = (37, 29, 21)  # x, y, z
BRICK = 8


def make_volume(dtype, dims=DIMS, seed=1):
    """A (z, y, x) array of `dtype` with an all-zero corner (unstored bricks)."""
    rng = np.random.default_rng(seed)
    x, y, z = dims
    if np.dtype(dtype).kind == "f":
        a = rng.random((z, y, x), dtype=np.float32).astype(dtype) * 100 - 20
    else:
        info = np.iinfo(dtype)
        a = rng.integers(info.min, info.max, size=(z, y, x), endpoint=True, dtype=dtype)
    a[:, :16, :16] = 0  # two by two columns of 8^3 bricks that are all background
    return a


def convert_array(tmp, name, array, **kw):
    raw = tmp / (name + ".raw")
    array.tofile(raw)
    store = tmp / (name + ".vdb")
    z, y, x = array.shape
    summary = svi.convert(str(raw), str(store), dims=(x, y, z), type=array.dtype, **kw)
    return store, summary


def next_level(a):
    """Level l+1 from level l as docs/store-format.md defines it: the mean of
    2x2x2 voxels, the far border clamped, integers rounded half away from zero."""
    pad = [(0, s % 2) for s in a.shape]
    p = np.pad(a, pad, mode="edge").astype(np.float64)
    z, y, x = p.shape
    m = p.reshape(z // 2, 2, y // 2, 2, x // 2, 2).sum(axis=(1, 3, 5)) / 8.0
    if a.dtype.kind == "f":
        return m.astype(a.dtype)
    return (np.sign(m) * np.floor(np.abs(m) + 0.5)).astype(a.dtype)


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("stores")
    out = {}
    for dtype in (np.uint8, np.uint16, np.float32):
        a = make_volume(dtype)
        store, summary = convert_array(tmp, np.dtype(dtype).name, a, brick=BRICK, spacing=(0.5, 1.0, 2.0))
        out[np.dtype(dtype).name] = (a, store, summary)
    return out


@pytest.fixture(params=["uint8", "uint16", "float32"])
def typed(request, stores):
    return stores[request.param]


def test_convert_summary_and_metadata(typed):
    a, path, summary = typed
    s = svi.Store(str(path))
    assert s.path == str(path)
    assert s.dims == DIMS and summary["dims"] == DIMS
    assert s.dtype == a.dtype and summary["dtype"] == a.dtype
    assert s.brick_size == BRICK
    assert s.spacing == (0.5, 1.0, 2.0)
    assert s.origin == (0.0, 0.0, 0.0)
    assert s.axes == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    assert s.world_frame == "as stored"
    assert s.background == 0.0
    assert s.value_range == (float(a.min()), float(a.max()))
    # Levels halve (rounding up) until one brick covers the volume.
    dims = list(DIMS)
    for lv in s.levels:
        assert lv["dims"] == tuple(dims)
        assert lv["bricks"] == tuple(-(-d // BRICK) for d in dims)
        dims = [-(-d // 2) for d in dims]
    assert max(s.levels[-1]["dims"]) <= BRICK
    assert len(s.levels) == summary["levels"]
    assert sum(lv["stored_bricks"] for lv in s.levels) == summary["stored_bricks"]
    assert "levels>" in repr(s)


def test_full_read_equals_source_dtype_kept(typed):
    a, path, _ = typed
    s = svi.Store(str(path))
    full = s.read(0)
    assert full.dtype == a.dtype
    assert full.shape == a.shape  # (z, y, x)
    assert full.flags.c_contiguous
    np.testing.assert_array_equal(full, a)


def test_pyramid_levels_are_the_box_filter(typed):
    a, path, _ = typed
    s = svi.Store(str(path))
    expect = a
    for level in range(len(s.levels)):
        got = s.read(level)
        assert got.dtype == a.dtype
        np.testing.assert_array_equal(got, expect, err_msg=f"level {level}")
        expect = next_level(expect)


REGIONS = [
    ((0, 0, 0), (1, 1, 1)),
    ((3, 5, 7), (20, 11, 9)),      # crosses bricks on every axis
    ((30, 20, 15), (7, 9, 6)),     # up to the far border (partial bricks)
    ((0, 0, 0), (16, 16, 21)),     # only unstored bricks: background
    ((8, 8, 8), (8, 8, 8)),        # exactly one brick
    ((36, 0, 0), (1, 29, 21)),     # the last x column
]


@pytest.mark.parametrize("origin,size", REGIONS)
def test_region_equals_subarray_of_full_level_and_source(typed, origin, size):
    a, path, _ = typed
    s = svi.Store(str(path))
    full = s.read(0)
    r = s.read(0, origin, size)
    (x, y, z), (sx, sy, sz) = origin, size
    assert r.shape == (sz, sy, sx) and r.dtype == a.dtype
    np.testing.assert_array_equal(r, full[z:z + sz, y:y + sy, x:x + sx])
    np.testing.assert_array_equal(r, a[z:z + sz, y:y + sy, x:x + sx])


@pytest.mark.parametrize("origin,size", [((0, 0, 0), (19, 15, 11)), ((5, 3, 2), (9, 9, 9)), ((18, 14, 10), (1, 1, 1))])
def test_region_of_level_1(typed, origin, size):
    a, path, _ = typed
    s = svi.Store(str(path))
    full1 = s.read(1)
    assert full1.shape == (11, 15, 19)
    (x, y, z), (sx, sy, sz) = origin, size
    r = s.read(1, origin, size)
    np.testing.assert_array_equal(r, full1[z:z + sz, y:y + sy, x:x + sx])
    np.testing.assert_array_equal(r, next_level(a)[z:z + sz, y:y + sy, x:x + sx])


def test_size_none_reads_to_the_end(typed):
    a, path, _ = typed
    s = svi.Store(str(path))
    np.testing.assert_array_equal(s.read(0, (10, 4, 3)), a[3:, 4:, 10:])
    np.testing.assert_array_equal(s.read(level=0, origin=[36, 28, 20]), a[20:, 28:, 36:])


def test_bricks_and_stats(typed):
    a, path, _ = typed
    s = svi.Store(str(path))
    B = BRICK
    x, y, z = DIMS
    expect = []
    for bz in range(-(-z // B)):
        for by in range(-(-y // B)):
            for bx in range(-(-x // B)):
                if np.any(a[bz * B:(bz + 1) * B, by * B:(by + 1) * B, bx * B:(bx + 1) * B] != 0):
                    expect.append((bx, by, bz))
    assert s.bricks(0) == expect  # z, y, x order
    assert s.levels[0]["stored_bricks"] == len(expect)
    assert s.brick_stats(0, 0, 0, 0) is None  # the zeroed corner
    for bx, by, bz in expect:
        part = a[bz * B:(bz + 1) * B, by * B:(by + 1) * B, bx * B:(bx + 1) * B]
        st = s.brick_stats(0, bx, by, bz)
        assert st["min"] == float(part.min()) and st["max"] == float(part.max())
        assert len(st["histogram"]) == 32 and sum(st["histogram"]) == part.size
        # The checksum covers the whole B^3 payload, background outside the volume.
        brick = np.zeros((B, B, B), dtype=a.dtype)
        brick[:part.shape[0], :part.shape[1], :part.shape[2]] = part
        assert st["checksum"] == zlib.crc32(brick.tobytes())
    for level in range(1, len(s.levels)):
        assert len(s.bricks(level)) == s.levels[level]["stored_bricks"]


def test_errors(stores, tmp_path):
    _, path, _ = stores["uint8"]
    s = svi.Store(str(path))
    n = len(s.levels)
    with pytest.raises(ValueError, match="level"):
        s.read(n)
    with pytest.raises(ValueError, match="level"):
        s.read(-1)
    with pytest.raises(ValueError, match="level"):
        s.bricks(n)
    with pytest.raises(ValueError, match="leaves level 0"):
        s.read(0, (30, 0, 0), (8, 1, 1))
    with pytest.raises(ValueError, match="leaves level 0"):
        s.read(0, (37, 0, 0))
    with pytest.raises(ValueError, match="leaves level 1"):
        s.read(1, (0, 0, 0), (20, 15, 11))
    with pytest.raises(ValueError, match="empty"):
        s.read(0, (0, 0, 0), (0, 4, 4))
    with pytest.raises(ValueError, match="negative"):
        s.read(0, (-1, 0, 0), (1, 1, 1))
    with pytest.raises(ValueError, match="three"):
        s.read(0, (0, 0), (1, 1, 1))
    with pytest.raises(ValueError, match="outside level 0"):
        s.brick_stats(0, 5, 0, 0)
    with pytest.raises(ValueError, match="level"):
        s.brick_stats(n, 0, 0, 0)
    # A path that is no store, and one that is no file.
    with pytest.raises(ValueError, match="missing.vdb"):
        svi.Store(str(tmp_path / "missing.vdb"))
    junk = tmp_path / "junk.vdb"
    junk.write_bytes(b"not a store at all" * 10)
    with pytest.raises(ValueError, match="junk.vdb"):
        svi.Store(str(junk))
    # The memory bound refuses larger arrays and says so.
    small = svi.Store(str(path), memory=1000)
    assert small.memory == 1000
    with pytest.raises(ValueError, match="memory"):
        small.read(0)
    assert small.read(0, (0, 0, 0), (10, 10, 10)).nbytes == 1000
    assert svi.Store(str(path), memory="1M").memory == 1 << 20
    with pytest.raises(ValueError, match="memory"):
        svi.Store(str(path), memory=0)
    # Conversion: raw without its geometry, unknown types, bad brick size.
    raw = tmp_path / "v.raw"
    np.zeros(8, np.uint8).tofile(raw)
    with pytest.raises(ValueError, match="dims"):
        svi.convert(str(raw), str(tmp_path / "o.vdb"), type="u8")
    with pytest.raises(ValueError, match="type"):
        svi.convert(str(raw), str(tmp_path / "o.vdb"), dims=(2, 2, 2), type="complex")
    with pytest.raises(ValueError, match="type"):
        svi.convert(str(raw), str(tmp_path / "o.vdb"), dims=(2, 2, 2), type=np.complex64)
    with pytest.raises(ValueError):
        svi.convert(str(raw), str(tmp_path / "o.vdb"), dims=(2, 2, 2), type="u8", brick=12)
    assert not (tmp_path / "o.vdb").exists()


def test_damaged_store_raises_oserror(stores, tmp_path):
    # Bytes flipped at places through the file: where they hit a chunk grid,
    # reading it raises OSError (a failed checksum); nothing else escapes.
    _, path, _ = stores["uint8"]
    data = path.read_bytes()
    raised = []
    for tenth in range(1, 10):
        at = len(data) * tenth // 10
        bad = tmp_path / f"bad{tenth}.vdb"
        bad.write_bytes(data[:at] + bytes(b ^ 0xFF for b in data[at:at + 16]) + data[at + 16:])
        try:
            s = svi.Store(str(bad))
            for level in range(len(s.levels)):
                s.read(level)
        except (OSError, ValueError) as e:
            raised.append((type(e), str(e)))
    assert any(t is OSError and "damaged" in m for t, m in raised), raised


def test_type_names_and_dtypes_convert_alike(tmp_path):
    a = make_volume(np.int16, dims=(9, 8, 7))
    raw = tmp_path / "a.raw"
    a.tofile(raw)
    svi.convert(str(raw), str(tmp_path / "a.vdb"), dims=(9, 8, 7), type="i16", brick=8)
    svi.convert(str(raw), str(tmp_path / "b.vdb"), dims=(9, 8, 7), type=np.int16, brick=8)
    for name in ("a.vdb", "b.vdb"):
        s = svi.Store(str(tmp_path / name))
        assert s.dtype == np.int16
        np.testing.assert_array_equal(s.read(), a)


# --- rendering -------------------------------------------------------------

@pytest.fixture(scope="module")
def ball_store(tmp_path_factory):
    """A ball in an empty 32^3 box: opaque where the ball is, empty around it."""
    tmp = tmp_path_factory.mktemp("ball")
    n = 32
    z, y, x = np.mgrid[0:n, 0:n, 0:n]
    r = np.sqrt((x - 15.5) ** 2 + (y - 15.5) ** 2 + (z - 15.5) ** 2)
    a = np.where(r < 10, 255, 0).astype(np.uint8)
    store, _ = convert_array(tmp, "ball", a, brick=16)
    return store


def test_render_alpha_where_the_volume_is(ball_store):
    img = svi.render(str(ball_store), width=64, height=48, technique="ea")
    assert img.dtype == np.float32 and img.shape == (48, 64, 4)
    alpha = img[..., 3]
    assert alpha[24, 32] > 0.5          # through the ball's centre
    assert alpha[0, 0] == 0 and alpha[47, 63] == 0  # past the box
    assert np.all((alpha >= 0) & (alpha <= 1))
    # Premultiplied: no colour where nothing is.
    assert np.all(img[alpha == 0][:, :3] == 0)
    with pytest.raises(ValueError, match="technique"):
        svi.render(str(ball_store), technique="nope")
    with pytest.raises(ValueError, match="level"):
        svi.render(str(ball_store), level=9)


def svi_exe():
    exe = os.environ.get("SVI_EXE") or shutil.which("svi")
    if not exe or not os.access(exe, os.X_OK):
        pytest.skip("no svi command (set SVI_EXE; ctest does)")
    return exe


@pytest.mark.parametrize("technique,extra,kw", [
    ("ea", [], {}),
    ("phong", ["--zoom", "1.5", "--view", "1,0.5,0.2", "--light", "dir:0,-1,-1"],
     {"zoom": 1.5, "view": (1, 0.5, 0.2), "lights": ["dir:0,-1,-1"]}),
])
def test_render_equals_the_cli(ball_store, tmp_path, technique, extra, kw):
    exr = tmp_path / "cli.exr"
    subprocess.run([svi_exe(), "render", str(ball_store), "-o", str(exr), "--size", "40x30",
                    "--technique", technique, "--tf", "grayscale", *extra],
                   check=True, capture_output=True)
    cli, attrs = svi.read_exr(str(exr))
    assert attrs["svi:technique"] == technique
    img = svi.render(str(ball_store), width=40, height=30, technique=technique, tf="grayscale", **kw)
    assert cli.shape == img.shape == (30, 40, 4)
    assert img[..., 3].max() > 0.5
    np.testing.assert_allclose(img, cli, rtol=0, atol=1e-5)


def test_read_exr_error(tmp_path):
    with pytest.raises(OSError):
        svi.read_exr(str(tmp_path / "none.exr"))


# --- must-show: a region of a store 16 times larger than memory ------------

BOUND = 8 << 20  # memory= of the reading process
ALLOWANCE = 16 << 20  # what reading needs besides the bound and the array: see below

MEASURE = textwrap.dedent("""
    import json, resource, sys
    def status(key):  # bytes, from /proc/self/status
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    import numpy, svi
    base = status("VmRSS")
    path, bound, origin, size, out = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3]), json.loads(sys.argv[4]), sys.argv[5]
    s = svi.Store(path, memory=bound)
    opened = status("VmRSS")
    a = s.read(1, origin, size)
    # The peak is this process image's high-water mark. ru_maxrss is printed
    # too but not used: Linux carries the parent's high-water mark into it
    # across fork and exec, so in a child of pytest it reads as pytest's peak.
    peak = status("VmHWM")
    ru_maxrss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    stored = s.levels[0]["stored_bytes"]
    print(json.dumps({"base": base, "opened": opened, "peak": peak, "ru_maxrss": ru_maxrss, "array": a.nbytes,
                      "cache": s.cache_stats(),
                      "level0_stored_bytes": stored}))
    sys.stdout.flush()
    numpy.save(out, a)  # after the measurement: the caller checks the voxels
""")


def test_level1_region_of_a_store_16x_memory(tmp_path):
    # 256 x 256 x 512 f32: 128 MiB of decoded voxels, every brick stored
    # (noise everywhere), 16 times the 8 MiB bound.
    x, y, z = 256, 256, 512
    rng = np.random.default_rng(7)
    src = tmp_path / "big.raw"
    with open(src, "wb") as f:
        for k in range(0, z, 64):
            rng.random((64, y, x), dtype=np.float32).tofile(f)
    store = tmp_path / "big.vdb"
    svi.convert(str(src), str(store), dims=(x, y, z), type="f32", memory="256M")
    s = svi.Store(str(store))
    level0 = s.levels[0]["stored_bytes"]
    assert s.levels[0]["stored_bricks"] == s.levels[0]["total_bricks"]
    assert level0 >= 16 * BOUND
    del s

    origin, size = [17, 5, 40], [96, 100, 160]  # level 1 is 128 x 128 x 256
    out = tmp_path / "region.npy"
    p = subprocess.run([sys.executable, "-c", MEASURE, str(store), str(BOUND), json.dumps(origin), json.dumps(size),
                        str(out)], check=True, capture_output=True, text=True, env=os.environ)
    m = json.loads(p.stdout)
    grown = m["peak"] - m["base"]
    MiB = 1 << 20
    print(f"\nstore: {level0 / MiB:.0f} MiB of decoded level-0 voxels ({level0 / BOUND:.0f}x memory={BOUND / MiB:.0f} MiB), "
          f"{store.stat().st_size / MiB:.0f} MiB on disk")
    print(f"region of level 1: {size[0]}x{size[1]}x{size[2]} f32 = {m['array'] / MiB:.2f} MiB")
    print(f"peak RSS (VmHWM) {m['peak'] / MiB:.1f} MiB, after import {m['base'] / MiB:.1f} MiB, after open "
          f"{m['opened'] / MiB:.1f} MiB: grew {grown / MiB:.1f} MiB <= bound {BOUND / MiB:.0f} "
          f"+ array {m['array'] / MiB:.2f} + allowance {ALLOWANCE / MiB:.0f} MiB "
          f"(ru_maxrss {m['ru_maxrss'] / MiB:.1f} MiB, inherited from pytest)")
    print(f"reader cache: peak {m['cache']['peak_bytes']} bytes, {m['cache']['chunks_opened']} chunks opened, "
          f"{m['cache']['bytes_read'] / MiB:.1f} MiB read from the file")
    assert m["array"] <= BOUND
    assert m["cache"]["peak_bytes"] <= BOUND
    # The allowance: the store's index and OpenVDB's file metadata, one brick
    # beside the array, and the code pages of OpenVDB, TBB and Blosc that the
    # first read touches (counted in RSS, not in the baseline after import).
    assert grown <= BOUND + m["array"] + ALLOWANCE

    # The voxels: the level-1 box filter of the source's matching block.
    a = np.load(out)
    mm = np.memmap(src, dtype=np.float32, mode="r", shape=(z, y, x))
    (ox, oy, oz), (sx, sy, sz) = origin, size
    block = np.asarray(mm[2 * oz:2 * (oz + sz), 2 * oy:2 * (oy + sy), 2 * ox:2 * (ox + sx)])
    np.testing.assert_array_equal(a, next_level(block))
    del mm
    # pytest keeps the folders of recent runs: not these 270 MB.
    src.unlink()
    store.unlink()
