"""The corrections a calibrated folder asks its readers to apply (INTERFACES.md §3)."""

import json

import numpy as np
import pytest

from rtiacq.core.errors import FormatError, InputError
from rtiacq.core.imagewrite import write_image
from rtiacq.core.lightfield import LightField, write_lightfield
from rtiacq.core.lp import write_lp
from rtiacq.core.mlic import MLIC
from rtiacq.core.stack_corrections import (
    FrameCorrections,
    corrections_from_calibration,
    warp_frame,
)


def _texture(h=64, w=80, seed=0):
    """A smooth (band-limited) random texture in [0.1, 0.9]."""
    rng = np.random.default_rng(seed)
    f = np.fft.rfft2(rng.standard_normal((h, w)))
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    f *= np.exp(-(fx ** 2 + fy ** 2) / (2 * 0.06 ** 2))
    t = np.fft.irfft2(f, s=(h, w))
    t = 0.1 + 0.8 * (t - t.min()) / (t.max() - t.min())
    return np.repeat(t[..., None], 3, axis=2).astype(np.float32)


def _shifted(img, du, dv):
    """The scene seen by a frame whose drift is (du, dv): a point at (u, v) of frame 1 is at
    (u + du, v + dv) here (exact periodic sub-pixel shift)."""
    h, w = img.shape[:2]
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.fftfreq(w)[None, :]
    ramp = np.exp(-2j * np.pi * (fx * du + fy * dv))
    return np.stack([np.real(np.fft.ifft2(np.fft.fft2(img[..., c]) * ramp))
                     for c in range(3)], -1).astype(np.float32)


def test_warp_frame_undoes_a_sub_pixel_drift():
    a = _texture()
    du, dv = 3.3, -1.7
    b = _shifted(a, du, dv)
    back = warp_frame(b, np.array([[1, 0, -du], [0, 1, -dv]]))
    inner = (slice(8, -8), slice(8, -8))
    err = np.abs(back[inner] - a[inner])
    print(f"warp: max error {err.max():.2e}")
    # measured 3.0e-3 of a 0.8 range: Lanczos-4 on a texture with detail up to ~0.15 cycles/px
    assert err.max() <= 4e-3


def test_corrections_apply_dark_then_warp_and_mask_the_border():
    a = _texture()
    dark = np.full_like(a, 0.05)
    du, dv = 4.0, 2.0
    frame = _shifted(a, du, dv) + dark
    corr = FrameCorrections.build(["f1.png", "F2.PNG"],
                                  [[[1, 0, 0], [0, 1, 0]], [[1, 0, -du], [0, 1, -dv]]],
                                  dark, "dark.png")
    assert corr.listed == ["dark", "registration"] and list(corr.warps) == ["f2.png"]
    out = corr.apply(frame, "f2.png")
    inner = (slice(8, -8), slice(8, -8))
    assert np.abs(out[inner] - a[inner]).max() <= 2e-3
    mask = corr.valid_mask((80, 64))
    # frame 2 holds frame 1's columns ≥ 4 only up to 80 − 4: the right strip came from outside
    assert mask[10:50, 10:70].all() and not mask[:, -3:].any() and not mask[-2:, :].any()


def _doc(names, warps=None, dark=None, written=False):
    return {"input": {"folder": ".", "frames": [{"name": n} for n in names]},
            "alignment": {"applied": warps is not None, "warps": warps},
            "intensity": {"dark_frame": dark},
            "stack": {"written": written, "folder": "frames", "space": "linear",
                      "corrections": []}}


def test_nothing_to_apply_when_written_or_nothing_measured(tmp_path):
    ident = [[[1, 0, 0], [0, 1, 0]]] * 2
    assert corrections_from_calibration(_doc(["a", "b"]), tmp_path, tmp_path) is None
    assert corrections_from_calibration(_doc(["a", "b"], ident), tmp_path, tmp_path) is None
    shifted = [[[1, 0, 0], [0, 1, 0]], [[1, 0, 2], [0, 1, 0]]]
    assert corrections_from_calibration(_doc(["a", "b"], shifted, written=True), tmp_path,
                                        tmp_path) is None


def test_bad_warps_and_missing_dark_are_clear_errors(tmp_path):
    with pytest.raises(FormatError, match="alignment.warps must be 2 2x3"):
        corrections_from_calibration(_doc(["a", "b"], [[[1, 0, 0]]]), tmp_path, tmp_path)
    with pytest.raises(InputError, match="dark frame dark.png named in calibration.json"):
        corrections_from_calibration(_doc(["a", "b"], dark="dark.png"), tmp_path, tmp_path)


def test_mlic_of_a_calibrated_folder_applies_dark_and_registration(tmp_path):
    """A reader of a calibrated folder (no written stack) gets the frames dark-subtracted
    and registered onto frame 1, as a 16-bit linear stack with the border masked."""
    src = tmp_path / "shots"
    src.mkdir()
    a = _texture()
    dark = np.full_like(a, 0.04)
    drifts = [(0.0, 0.0), (2.5, -1.25), (-3.0, 2.0)]
    names = [f"f{i + 1}.png" for i in range(3)]
    for nm, (du, dv) in zip(names, drifts, strict=True):
        write_image(src / nm, np.clip(_shifted(a, du, dv) + dark, 0, 1), bits=16)
    write_image(src / "dark.png", dark, bits=16)
    out = tmp_path / "cal"
    out.mkdir()
    dirs = np.array([[0, 0, 1.0], [0.6, 0, 0.8], [0, 0.6, 0.8]])
    write_lp(out / "lights.lp", names, dirs)
    write_lightfield(out / "lightfield.npz", LightField.constant(names, dirs, (80, 64)))
    warps = [[[1, 0, -du], [0, 1, -dv]] for du, dv in drifts]
    doc = _doc(names, warps, dark="dark.png")
    doc["input"]["folder"] = "../shots"
    (out / "calibration.json").write_text(json.dumps(doc))
    m = MLIC.from_folder(out)
    assert m.encoding == "linear" and m.dtype == np.uint16
    assert m.metadata["corrections"] == ["dark", "registration"]
    inner = (slice(8, -8), slice(8, -8))
    for i in range(3):
        err = np.abs(m.frame(i)[inner] - a[inner])
        assert err.max() <= 3e-3, (i, err.max())
    assert m.mask is not None and not m.mask[:, :2].any() and m.mask[20:40, 10:70].all()
