import json
import warnings

import numpy as np
import pytest

from rtiacq.core.errors import InputError, RtiacqWarning
from rtiacq.core.imageio import read_float
from rtiacq.core.imagewrite import write_image
from rtiacq.core.lightfield import LightField, write_lightfield
from rtiacq.core.lp import write_lp
from rtiacq.core.mlic import MLIC


def _dirs(n):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([0.5 * np.cos(t), 0.5 * np.sin(t), np.full(n, np.sqrt(0.75))], 1)


def _folder(tmp_path, n=5, w=40, h=23, bits=8, ext=".png", seed=0):
    rng = np.random.default_rng(seed)
    dt = np.uint8 if bits == 8 else np.uint16
    px = rng.integers(0, np.iinfo(dt).max + 1, (n, h, w, 3), dtype=dt)
    names = [f"image{i + 1:02d}{ext}" for i in range(n)]
    for name, p in zip(names, px, strict=True):
        write_image(tmp_path / name, p)
    write_lp(tmp_path / "dirs.lp", names, _dirs(n))
    return px, names


@pytest.mark.parametrize("bits", [8, 16])
def test_from_folder_in_memory(tmp_path, bits):
    px, names = _folder(tmp_path, bits=bits)
    m = MLIC.from_folder(tmp_path)
    assert not m.on_disk and m.n_frames == 5 and m.size_px == (40, 23)
    assert m.names == names and m.encoding == ("srgb" if bits == 8 else "linear")
    assert np.allclose(m.directions, _dirs(5), atol=1e-6)
    assert np.array_equal(m.native(3), px[3])
    assert np.array_equal(m.frame(2), read_float(tmp_path / names[2]))
    got = list(m.bands(rows=7))
    assert [(a, b) for a, b, _ in got] == [(0, 7), (7, 14), (14, 21), (21, 23)]
    full = np.concatenate([b for _, _, b in got], axis=1)
    assert full.dtype == np.float32 and full.shape == (5, 23, 40, 3)
    assert np.array_equal(full[1], m.frame(1))
    srgb = np.concatenate([b for _, _, b in m.bands(rows=10, space="srgb")], axis=1)
    assert np.array_equal(srgb[0], m.frame(0, space="srgb"))
    assert m.metadata["matched_by"] == "name"


@pytest.mark.parametrize("bits", [8, 16])
def test_on_disk_cache_gives_the_same_bands(tmp_path, bits):
    px, _ = _folder(tmp_path, n=6, w=57, h=31, bits=bits)
    mem = MLIC.from_folder(tmp_path)
    cache = tmp_path / "cache"
    disk = MLIC.from_folder(tmp_path, memory_budget_mb=0.01, cache_dir=cache)
    assert disk.on_disk and not mem.on_disk
    files = list(cache.glob("*.npy"))
    assert len(files) == 1
    # the cache is one .npy at native depth
    arr = np.load(files[0], mmap_mode="r")
    assert arr.dtype == px.dtype and arr.shape == (6, 31, 57, 3)
    assert np.array_equal(arr, px)
    del arr
    for space in ("linear", "srgb"):
        a = list(mem.bands(rows=5, space=space))
        b = list(disk.bands(rows=5, space=space))
        assert len(a) == len(b) == 7
        for (a0, a1, x), (b0, b1, y) in zip(a, b, strict=True):
            assert (a0, a1) == (b0, b1) and np.array_equal(x, y)
    # bands are read into one reused native buffer of band size
    buf = disk._store._buf
    assert buf is not None and buf.shape == (6, 5, 57, 3)
    assert np.array_equal(disk.native(4), px[4])
    assert np.array_equal(disk.frame(4), mem.frame(4))
    disk.close()
    assert not files[0].exists()


def test_from_arrays_and_budget(tmp_path):
    px = np.random.default_rng(1).integers(0, 65536, (4, 9, 11, 3), dtype=np.uint16)
    m = MLIC.from_arrays(px, _dirs(4), encoding="linear")
    m2 = MLIC.from_arrays(px, _dirs(4), encoding="linear", memory_budget_mb=1e-4,
                          cache_dir=tmp_path)
    assert not m.on_disk and m2.on_disk
    for (_, _, x), (_, _, y) in zip(m.bands(rows=4), m2.bands(rows=4), strict=True):
        assert np.array_equal(x, y)
    assert np.allclose(np.linalg.norm(m.directions, axis=1), 1)
    with m2:
        pass
    assert not list(tmp_path.glob("*.npy"))
    f = MLIC.from_arrays(np.full((2, 3, 4, 3), 0.5, np.float32), None, encoding="srgb")
    assert f.directions is None
    assert np.allclose(f.frame(0, space="srgb"), 0.5)
    assert np.allclose(f.frame(0), 0.21404114)


def test_with_lights_and_lightfield(tmp_path):
    px, names = _folder(tmp_path, n=3)
    m = MLIC.from_folder(tmp_path)
    lf = LightField.constant(names, _dirs(3)[::-1], m.size_px)
    m2 = m.with_lights(_dirs(3)[::-1], lightfield=lf)
    assert np.allclose(m2.directions, _dirs(3)[::-1]) and m2.lightfield is lf
    assert np.array_equal(m2.native(0), px[0])


def test_calibration_folder_lightfield_reordered(tmp_path):
    src = tmp_path / "shots"
    src.mkdir()
    _, names = _folder(src, n=3)
    cal = tmp_path / "cal"
    cal.mkdir()
    write_lp(cal / "lights.lp", names, _dirs(3))
    rev = names[::-1]
    lf = LightField.constant(rev, _dirs(3)[::-1], (40, 23))
    write_lightfield(cal / "lightfield.npz", lf)
    (cal / "calibration.json").write_text(json.dumps(
        {"format_version": "1.0", "input": {"folder": "../shots"}, "stack": {"written": False}}))
    m = MLIC.from_folder(cal)
    assert m.lightfield.frames == names
    d, _ = m.lightfield.sample(0, 3.0, 4.0)
    assert np.allclose(d, _dirs(3)[0], atol=1e-6)


def test_truncated_frame_fails_and_leaves_no_cache(tmp_path):
    _folder(tmp_path, n=4, ext=".jpg")
    p = tmp_path / "image03.jpg"
    p.write_bytes(p.read_bytes()[:-300])
    cache = tmp_path / "cache"
    with pytest.raises(InputError) as ei:
        MLIC.from_folder(tmp_path, memory_budget_mb=0.001, cache_dir=cache)
    assert "image03.jpg" in str(ei.value) and "truncated" in str(ei.value)
    assert not list(cache.glob("*"))


def test_real_set_decodes(shared_data):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RtiacqWarning)
        m = MLIC.from_folder(shared_data / "realrti/item12")
    assert m.n_frames == 47 and m.size_px == (500, 500) and m.dtype == np.uint8
    _, _, band = next(m.bands(rows=16))
    assert band.shape == (47, 16, 500, 3) and 0 <= band.min() and band.max() <= 1


_RSS_SCRIPT = r"""
import resource, sys
import numpy as np
from rtiacq.core.framecache import FrameStore
from rtiacq.core.mlic import MLIC, Frame
n, h, w = 40, 1200, 1600            # 40 x 1600 x 1200 x 3 x 2 B = 461 MB on disk
store = FrameStore((n, h, w, 3), np.uint16, on_disk=True, cache_dir=sys.argv[1])
rng = np.random.default_rng(0)
frame = rng.integers(0, 65535, (h, w, 3), dtype=np.uint16)
for i in range(n):
    store.put(i, frame)
m = MLIC([Frame(f"f{i}", None, None) for i in range(n)], store, encoding="linear")
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
total = 0.0
for v0, v1, band in m.bands(rows=8):
    total += float(band[:, :, ::97].sum())
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(base, peak, total)
m.close()
"""


@pytest.mark.slow
def test_resident_memory_bounded_for_a_big_stack(tmp_path):
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _RSS_SCRIPT, str(tmp_path)], check=True,
                         capture_output=True, text=True).stdout.split()
    base, peak = float(out[0]), float(out[1])
    # one band is 40 x 8 x 1600 x 3: 3 MB native + 6 MB float; the stack is 461 MB
    assert peak - base < 64, (base, peak)
    assert not list(tmp_path.glob("*.npy"))


def test_light_rows(tmp_path):
    _, names = _folder(tmp_path, n=3)
    m = MLIC.from_folder(tmp_path)
    d, k = m.light_rows(1, 2, 5)
    assert d.shape == (3, 40, 3) and np.allclose(d, _dirs(3)[1], atol=1e-6) and np.all(k == 1)
    lf = LightField.constant(names, _dirs(3), m.size_px, intensity=np.array([1, 2, 3]))
    d2, k2 = m.with_lights(_dirs(3), lightfield=lf).light_rows(2, 0, 4)
    assert np.allclose(d2, _dirs(3)[2], atol=1e-6) and np.allclose(k2, 3)
    with pytest.raises(InputError, match="no light direction"):
        MLIC.from_arrays(np.zeros((1, 2, 2, 3), np.uint8), None, encoding="srgb").light_rows(
            0, 0, 1)


def test_raw_stack_is_linear_16bit_with_one_white_balance(tmp_path, shared_data):
    src = shared_data / "raw" / "RAW_KODAK_DC50.KDC"
    for i in range(2):
        (tmp_path / f"shot{i}.kdc").symlink_to(src)
    m = MLIC.from_folder(tmp_path)
    assert m.encoding == "linear" and m.dtype == np.uint16 and m.size_px == (768, 512)
    assert np.array_equal(m.native(0), m.native(1))
    wb = MLIC.from_folder(tmp_path, raw_wb=(2.0, 1.0, 1.0, 1.0))
    r0, r1 = m.native(0)[..., 0].astype(float), wb.native(0)[..., 0].astype(float)
    assert r1.mean() > 1.5 * r0.mean()  # the given balance is applied

