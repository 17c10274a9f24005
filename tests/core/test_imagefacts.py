import numpy as np
import pytest

from rtiacq.core.imagefacts import exposure_s, has_srgb_profile, icc_is_srgb


def test_exposure_from_exif(tmp_path):
    from PIL import Image

    im = Image.fromarray(np.zeros((8, 8, 3), np.uint8))
    exif = Image.Exif()
    exif.get_ifd(0x8769)[33434] = 0.004
    p = tmp_path / "e.jpg"
    im.save(p, exif=exif)
    assert exposure_s(p) == pytest.approx(0.004)
    q = tmp_path / "n.png"
    im.save(q)
    assert exposure_s(q) is None


def test_srgb_profile_detection(tmp_path):
    from PIL import Image, ImageCms

    srgb = ImageCms.ImageCmsProfile(ImageCms.createProfile("sRGB")).tobytes()
    lab = ImageCms.ImageCmsProfile(ImageCms.createProfile("LAB")).tobytes()
    assert icc_is_srgb(srgb) and not icc_is_srgb(lab)
    im = Image.fromarray(np.zeros((4, 4), np.uint16))
    im.save(tmp_path / "s.png", icc_profile=srgb)
    im.save(tmp_path / "l.png", icc_profile=lab)
    im.save(tmp_path / "n.png")
    assert has_srgb_profile(tmp_path / "s.png")
    assert not has_srgb_profile(tmp_path / "l.png") and not has_srgb_profile(tmp_path / "n.png")


def _jpeg_with_lens(path, *, focal=None, res=None, unit=None, width=None):
    from PIL import Image

    im = Image.fromarray(np.full((30, 40, 3), 128, np.uint8))
    exif = Image.Exif()
    ifd = exif.get_ifd(0x8769)
    for tag, val in ((37386, focal), (41486, res), (41488, unit), (40962, width)):
        if val is not None:
            ifd[tag] = val
    im.save(path, exif=exif)


def test_lens_from_exif(tmp_path, shared_data):
    from rtiacq.core.imagefacts import lens_mm

    p = tmp_path / "a.jpg"
    _jpeg_with_lens(p, focal=35.0, res=40 / 2.4, unit=3)  # 40 px over 2.4 cm
    focal, sensor = lens_mm(p)
    assert focal == pytest.approx(35.0) and sensor == pytest.approx(24.0, rel=1e-4)
    _jpeg_with_lens(p, focal=50.0, res=2000.0, width=4000)  # inches; the saved width
    assert lens_mm(p)[1] == pytest.approx(4000 / 2000 * 25.4, rel=1e-4)
    _jpeg_with_lens(p, focal=50.0)  # no focal-plane resolution: no sensor width
    assert lens_mm(p) is None
    # the marble's Canon EOS Rebel T3i: 50 mm, FocalPlaneXResolution 2864.09 px/inch at 2592
    marble = shared_data / "simplertidome" / "marble_one_sphere" / "006_00_capt0000.jpg"
    focal, sensor = lens_mm(marble)
    assert focal == 50.0 and sensor == pytest.approx(22.99, abs=0.01)


@pytest.mark.parametrize("ext", [".jpg", ".png"])
def test_lens_exif_embedded_reads_back_and_leaves_pixels(tmp_path, ext):
    from rtiacq.core.imagefacts import lens_exif, lens_mm
    from rtiacq.core.imageio import read_image
    from rtiacq.core.imagewrite import write_image

    rgb = np.random.default_rng(1).integers(0, 256, (48, 64, 3), dtype=np.uint8)
    plain, tagged = tmp_path / f"plain{ext}", tmp_path / f"tagged{ext}"
    write_image(plain, rgb)
    write_image(tagged, rgb, exif=lens_exif(35.0, 23.5, 64))
    assert lens_mm(plain) is None
    focal, sensor = lens_mm(tagged)
    assert focal == pytest.approx(35.0, abs=1e-6) and sensor == pytest.approx(23.5, rel=1e-6)
    np.testing.assert_array_equal(read_image(tagged).pixels, read_image(plain).pixels)


def test_exif_not_embedded_in_tiff(tmp_path):
    from rtiacq.core.imagefacts import lens_exif
    from rtiacq.core.imagewrite import write_image

    with pytest.raises(ValueError, match="JPEG and PNG"):
        write_image(tmp_path / "a.tif", np.zeros((4, 4, 3), np.uint16),
                    exif=lens_exif(35.0, 23.5, 4))
    assert not (tmp_path / "a.tif").exists()
