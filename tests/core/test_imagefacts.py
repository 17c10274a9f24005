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
