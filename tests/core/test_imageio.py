import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtiacq.core.colour import srgb_to_linear
from rtiacq.core.errors import InputError
from rtiacq.core.imageio import (
    image_size,
    read_float,
    read_gray,
    read_image,
    to_float,
)
from rtiacq.core.imagewrite import write_image


def _rand16(h=37, w=53, seed=0):
    return np.random.default_rng(seed).integers(0, 65536, (h, w, 3), dtype=np.uint16)


@pytest.mark.parametrize("ext", [".png", ".tif"])
def test_16bit_round_trip_exact(tmp_path, ext):
    px = _rand16()
    p = tmp_path / f"a{ext}"
    write_image(p, px)
    d = read_image(p)
    assert d.pixels.dtype == np.uint16 and d.encoding == "linear"
    assert np.array_equal(d.pixels, px)  # exact, RGB order kept
    assert image_size(p) == (53, 37)
    assert read_image(p, space="srgb").encoding == "srgb"


@pytest.mark.parametrize("ext", [".png", ".tif"])
def test_8bit_round_trip_exact_and_srgb(tmp_path, ext):
    px = np.random.default_rng(1).integers(0, 256, (20, 30, 3), dtype=np.uint8)
    p = tmp_path / f"a{ext}"
    write_image(p, px)
    d = read_image(p)
    assert d.encoding == "srgb" and np.array_equal(d.pixels, px)
    lin = read_float(p)
    ref = srgb_to_linear(px.astype(np.float64) / 255)
    assert lin.dtype == np.float32 and np.max(np.abs(lin - ref)) < 1e-6


def test_rgb_order_and_jpeg(tmp_path):
    px = np.zeros((16, 16, 3), np.uint8)
    px[..., 0] = 250  # pure red
    p = tmp_path / "r.jpg"
    write_image(p, px, quality=100)
    d = read_image(p)
    assert d.pixels[..., 0].mean() > 240 and d.pixels[..., 2].mean() < 10


def test_float_quantised(tmp_path):
    f = np.linspace(0, 1, 3 * 64 * 4).reshape(4, 64, 3)
    p = tmp_path / "f.png"
    write_image(p, f, bits=16)
    d = read_image(p)
    assert np.array_equal(d.pixels, np.rint(f * 65535).astype(np.uint16))
    assert np.max(np.abs(to_float(d.pixels, "linear") - f)) <= 0.5 / 65535 + 1e-7


def test_icc_srgb_16bit_png_is_srgb(tmp_path):
    from PIL import Image, ImageCms

    icc = ImageCms.ImageCmsProfile(ImageCms.createProfile("sRGB")).tobytes()
    p = tmp_path / "icc.png"
    # Pillow writes 16-bit PNG only as grey; the reader replicates grey to RGB
    Image.fromarray(np.zeros((4, 4), np.uint16)).save(p, icc_profile=icc)
    assert read_image(p).pixels.dtype == np.uint16
    assert read_image(p).encoding == "srgb"


def test_icc_srgb_16bit_tiff_is_srgb(tmp_path):
    import tifffile
    from PIL import ImageCms

    icc = ImageCms.ImageCmsProfile(ImageCms.createProfile("sRGB")).tobytes()
    p = tmp_path / "icc.tif"
    tifffile.imwrite(p, _rand16(8, 8), photometric="rgb", iccprofile=icc)
    d = read_image(p)
    assert d.encoding == "srgb" and d.pixels.dtype == np.uint16


def test_raw_kodak(shared_data):
    p = shared_data / "raw" / "RAW_KODAK_DC50.KDC"
    d = read_image(p)
    assert d.encoding == "linear" and d.pixels.dtype == np.uint16
    assert d.pixels.shape == (512, 768, 3)
    assert image_size(p) == (768, 512)
    # linear and no auto-brightness: the mean is far below what a gamma curve gives
    assert 0 < d.pixels.mean() < 0.5 * 65535


def test_bad_inputs_name_the_file(tmp_path):
    px = np.random.default_rng(2).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    good = tmp_path / "good.jpg"
    write_image(good, px)
    data = good.read_bytes()
    cases = {
        "trunc.jpg": data[: len(data) * 2 // 3],
        "trunc.png": None,
        "garbage.png": b"not a png at all",
        "fake.nef": b"\x00" * 1000,
        "empty.tif": b"",
    }
    write_image(tmp_path / "full.png", px)
    cases["trunc.png"] = (tmp_path / "full.png").read_bytes()[:-200]
    import tifffile

    tifffile.imwrite(tmp_path / "full.tif", _rand16(64, 64), photometric="rgb")
    cases["trunc.tif"] = (tmp_path / "full.tif").read_bytes()[:20000]
    write_image(tmp_path / "full2.tif", _rand16(64, 64))
    cases["trunc2.tif"] = (tmp_path / "full2.tif").read_bytes()[:-100]
    for name, blob in cases.items():
        p = tmp_path / name
        p.write_bytes(blob)
        for reader in (read_image, read_gray):
            with pytest.raises(InputError) as ei:
                reader(p)
            msg = str(ei.value)
            assert name in msg and "\n" not in msg, msg
    for reader in (read_image, read_gray):
        with pytest.raises(InputError, match="missing.jpg"):
            reader(tmp_path / "missing.jpg")


def test_gray_of_a_jpeg_is_the_luma_of_its_rgb(tmp_path):
    """read_gray decodes a JPEG's own Y channel: within one code value of the Rec. 601 gray of
    read_image's RGB wherever the RGB does not clip; other files give that gray exactly."""
    import cv2

    rng = np.random.default_rng(5)
    yy, xx = np.mgrid[0:96, 0:128]
    px = np.stack([40 + xx, 30 + yy, 200 - xx], axis=2).astype(np.float64)
    px = np.clip(px + rng.normal(0, 3, px.shape), 0, 255).astype(np.uint8)
    for ext in ("jpg", "png"):
        p = tmp_path / f"g.{ext}"
        write_image(p, px)
        g = read_gray(p)
        ref = cv2.cvtColor(read_image(p).pixels, cv2.COLOR_RGB2GRAY)
        assert g.shape == (96, 128) and g.dtype == np.uint8
        d = np.abs(g.astype(int) - ref)
        if ext == "png":
            assert d.max() == 0
        else:
            assert d.max() <= 1 and d.mean() < 0.2, (d.max(), d.mean())


def test_jpeg_with_trailing_data_is_fine(tmp_path):
    px = np.random.default_rng(3).integers(0, 256, (32, 32, 3), dtype=np.uint8)
    p = tmp_path / "t.jpg"
    write_image(p, px)
    p.write_bytes(p.read_bytes() + b"TRAILER-DATA")
    assert read_image(p).pixels.shape == (32, 32, 3)
    q = tmp_path / "t.png"
    write_image(q, px)
    q.write_bytes(q.read_bytes() + b"\x00" * 10)
    assert np.array_equal(read_image(q).pixels, px)


@pytest.mark.parametrize("bits", [8, 16])
@pytest.mark.parametrize("encoding", ["srgb", "linear"])
@pytest.mark.parametrize("space", ["srgb", "linear"])
def test_to_float_all_levels_match_the_curve(bits, encoding, space):
    from rtiacq.core.colour import linear_to_srgb

    top = 2 ** bits - 1
    levels = np.arange(top + 1, dtype=np.uint8 if bits == 8 else np.uint16)
    px = np.ascontiguousarray(np.stack([levels] * 3, -1)[None])  # (1, L, 3)
    got = to_float(px[:, ::-1], encoding, space=space)[:, ::-1]  # non-contiguous input too
    x = levels.astype(np.float64) / top
    ref = x if encoding == space else (srgb_to_linear(x) if encoding == "srgb"
                                       else linear_to_srgb(x))
    assert got.dtype == np.float32 and got.shape == px.shape
    assert np.max(np.abs(got[0, :, 1] - ref)) < 1e-7


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 40), st.integers(1, 40), st.sampled_from([".png", ".tif"]),
       st.integers(0, 2**32 - 1))
def test_16bit_round_trip_property(tmp_path_factory, w, h, ext, seed):
    px = np.random.default_rng(seed).integers(0, 65536, (h, w, 3), dtype=np.uint16)
    p = tmp_path_factory.mktemp("rt") / f"x{ext}"
    write_image(p, px)
    assert np.array_equal(read_image(p).pixels, px)

