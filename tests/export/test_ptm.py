"""`.ptm` writer ↔ reader round trips, the HP JPEG-LRGB sample, refusals and bad input."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from _export_models import make

from rtiacq.core.errors import ExportError, FormatError
from rtiacq.export.ptm import encode_ptm_file, read_ptm, read_ptm_file, write_ptm
from rtiacq.fit.render import render


@pytest.mark.parametrize("kind", ["ptm", "lptm"])
def test_uncompressed_round_trip_within_half_step(tmp_path, kind):
    m = make(kind, size=(37, 23))
    path = write_ptm(tmp_path / "m.ptm", m)
    f = read_ptm_file(path)
    assert f.format == ("PTM_FORMAT_RGB" if kind == "ptm" else "PTM_FORMAT_LRGB")
    back = read_ptm(path)
    assert back.model == kind and back.size_px == (37, 23)
    # half a quantisation step of each coefficient's scale (0–255 units → 0–1 model units)
    from rtiacq.fit.basis import RELIGHT_TO_PTM_INDEX
    half = f.scale[list(RELIGHT_TO_PTM_INDEX)] / 255.0 / 2.0
    err = np.abs(back.coeffs.astype(np.float64) - m.coeffs)  # (H, W, 6, C)
    assert np.all(err <= half[None, None, :, None] * (1 + 1e-4) + 1e-7)
    if kind == "lptm":
        assert np.max(np.abs(back.chroma - m.chroma)) <= 0.5 / 255 + 1e-6
    # lossless: re-encoding what was read gives the same bytes
    assert encode_ptm_file(f) == path.read_bytes()


def test_rows_are_bottom_up(tmp_path):
    m = make("ptm", size=(8, 5))
    c = np.zeros_like(m.coeffs)
    c[0, :, 0, :] = 0.9  # top row bright constant term
    m = replace(m, coeffs=c)
    f = read_ptm_file(write_ptm(tmp_path / "m.ptm", m))
    data = (tmp_path / "m.ptm").read_bytes()
    body = np.frombuffer(data[-18 * 8 * 5:], np.uint8).reshape(3, 5, 8, 6)
    # a5 (constant) of the top picture row is in the LAST stored row of each colour block
    assert np.all(body[:, -1, :, 5] == 255) and np.all(body[:, 0, :, 5] < 255)
    assert f.coeff_bytes[0, 0, 0, 5] == 255


def test_header_follows_rtiviewer_rules(tmp_path):
    data = write_ptm(tmp_path / "m.ptm", make("lptm")).read_bytes()
    lines = data.split(b"\n")[:6]
    assert lines[0] == b"PTM_1.2" and lines[1] == b"PTM_FORMAT_LRGB"
    assert lines[2] == b"40" and lines[3] == b"30"  # width and height on separate lines
    assert b"\r" not in b"\n".join(lines) and not lines[4].endswith(b" ")
    assert all(0 <= int(b) <= 255 for b in lines[5].split())


def test_jpeg_lrgb_round_trip(tmp_path):
    m = make("lptm", size=(48, 32))
    path = write_ptm(tmp_path / "j.ptm", m, jpeg=True, quality=95)
    back = read_ptm(path)
    assert read_ptm_file(path).format == "PTM_FORMAT_JPEG_LRGB"
    a = render(m, np.array([0.3, 0.2, 0.93]))
    b = render(back, np.array([0.3, 0.2, 0.93]))
    psnr = 10 * np.log10(1.0 / np.mean((a - b) ** 2))
    assert psnr > 35.0


def test_hp_tablet_jpeg_lrgb(shared_data):
    path = shared_data / "ptm" / "tablet1.ptm"
    f = read_ptm_file(path)
    assert (f.format, f.width, f.height) == ("PTM_FORMAT_JPEG_LRGB", 512, 512)
    assert f.bias.tolist() == [160, 160, 160, 127, 127, 0]
    m = read_ptm(path)
    # FORMATS.md §2.4: +x lights the right edge, +y the top edge of the tablet
    def grey(light):
        return render(m, np.array(light, float) / np.linalg.norm(light)).mean(axis=-1)
    right, left = grey([0.8, 0, 0.6]), grey([-0.8, 0, 0.6])
    top, bottom = grey([0, 0.8, 0.6]), grey([0, -0.8, 0.6])
    band = slice(200, 312)
    assert right[band, 400:460].mean() > left[band, 400:460].mean() + 0.05
    assert left[band, 50:110].mean() > right[band, 50:110].mean() + 0.05
    assert top[60:120, band].mean() > bottom[60:120, band].mean() + 0.05
    img = np.clip(render(m, np.array([0, 0, 1.0])), 0, 1)
    assert 0.2 < img.mean() < 0.8 and np.all(np.isfinite(img))


def test_refusals(tmp_path):
    with pytest.raises(ExportError, match="refit with --fit-space srgb"):
        write_ptm(tmp_path / "a.ptm", make("ptm", fit_space="linear"))
    with pytest.raises(ExportError, match="stores only ptm, lptm"):
        write_ptm(tmp_path / "b.ptm", make("hsh"))
    assert not list(tmp_path.iterdir())


def test_bad_input_one_line_naming_file(tmp_path):
    good = write_ptm(tmp_path / "g.ptm", make("ptm")).read_bytes()
    cases = {"magic.ptm": b"PTX_9\n" + good[8:], "trunc.ptm": good[: len(good) - 100],
             "fmt.ptm": good.replace(b"PTM_FORMAT_RGB", b"PTM_FORMAT_LUT", 1),
             "head.ptm": good[:30]}
    for name, data in cases.items():
        p = tmp_path / name
        p.write_bytes(data)
        with pytest.raises(FormatError) as ei:
            read_ptm(p)
        msg = str(ei.value)
        assert str(p) in msg and "\n" not in msg


def test_writer_leaves_nothing_on_failure(tmp_path, monkeypatch):
    """A write that dies half-way (disk full) leaves the old file and no temporary sibling."""
    from pathlib import Path

    real = Path.write_bytes

    def half_then_fail(self, data):
        real(self, data[: len(data) // 2])
        raise OSError("No space left on device")

    target = tmp_path / "x.ptm"
    target.write_bytes(b"old")
    monkeypatch.setattr(Path, "write_bytes", half_then_fail)
    with pytest.raises(OSError):
        write_ptm(target, make("ptm"))
    monkeypatch.undo()
    assert target.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["x.ptm"]


def test_jpeg_lrgb_width_cropped_to_multiple_of_8(tmp_path):
    from rtiacq.core.errors import RtiacqWarning

    with pytest.warns(RtiacqWarning, match="cropped to 40"):
        path = write_ptm(tmp_path / "c.ptm", make("lptm", size=(45, 16)), jpeg=True)
    assert read_ptm(path).size_px == (40, 16)


def _jpeg_ptm(fmt, planes, *, transform, order, ref):
    """A hand-made JPEG PTM: ``planes`` (S, H, W) uint8 stored streams (bottom-up rows)."""
    from rtiacq.export._planes import encode_plane

    S, h, w = planes.shape
    streams = [encode_plane(np.ascontiguousarray(p), "jpg", quality=100) for p in planes]
    j = " ".join
    head = (f"PTM_1.2\n{fmt}\n{w}\n{h}\n" + j(["1.0"] * 6) + "\n" + j(["0"] * 6) + "\n100\n"
            + j(map(str, transform)) + "\n" + j(["0"] * S) + "\n" + j(["0"] * S) + "\n"
            + j(map(str, order)) + "\n" + j(map(str, ref)) + "\n"
            + j(str(len(s)) for s in streams) + "\n" + j(["0"] * S) + "\n")
    return head.encode() + b"".join(streams)


def test_jpeg_prediction_inversion_and_rgb_layout(tmp_path):
    """Constant planes (exact in JPEG) check FORMATS.md §2.4 decoding: ``order[k]`` is the
    position of stream k, ``value = stored + ref − 128`` with the reference inverted when
    transform is 1, and ``PTM_FORMAT_JPEG_RGB`` stream i = colour i div 6, coefficient i mod 6."""
    h, w = 16, 16
    vals = np.array([10, 140, 30, 40, 50, 60, 70, 80, 90])
    planes = np.stack([np.full((h, w), v, np.uint8) for v in vals])
    # stream 1 predicted from stream 5 inverted; stream 5 decoded before 1
    order = [0, 8, 1, 2, 3, 4, 5, 6, 7]
    transform = [0, 1, 0, 0, 0, 0, 0, 0, 0]
    ref = [-1, 5, -1, -1, -1, -1, -1, -1, -1]
    p = tmp_path / "pred.ptm"
    p.write_bytes(_jpeg_ptm("PTM_FORMAT_JPEG_LRGB", planes, transform=transform, order=order, ref=ref))
    f = read_ptm_file(p)
    assert f.coeff_bytes[0, 0, 0, 1] == (140 + (255 - 60) - 128) % 256
    assert f.coeff_bytes[0, 0, 0, 5] == 60 and f.rgb_bytes[0, 0].tolist() == [70, 80, 90]
    planes18 = np.stack([np.full((h, w), 10 * i + 5, np.uint8) for i in range(18)])
    p = tmp_path / "rgb.ptm"
    p.write_bytes(_jpeg_ptm("PTM_FORMAT_JPEG_RGB", planes18, transform=[0] * 18,
                            order=list(range(18)), ref=[-1] * 18))
    f = read_ptm_file(p)
    assert f.coeff_bytes.shape == (h, w, 3, 6)
    assert f.coeff_bytes[3, 4, 1, 2] == 10 * (6 + 2) + 5  # green, a2
    assert read_ptm(p).model == "ptm"


def test_lrgb_version_1_1_interleaved_layout(tmp_path):
    """PTM_1.1 LRGB stores one block of 9 bytes per pixel (a0…a5 R G B), rows bottom-up."""
    m = make("lptm", size=(12, 7))
    f = read_ptm_file(write_ptm(tmp_path / "v12.ptm", m))
    body = np.concatenate([f.coeff_bytes[:, :, 0, :], f.rgb_bytes], axis=-1)[::-1].tobytes()
    head = ("PTM_1.1\nPTM_FORMAT_LRGB\n12\n7\n" + " ".join(f"{s:.9g}" for s in f.scale) + "\n"
            + " ".join(str(b) for b in f.bias) + "\n").encode()
    (tmp_path / "v11.ptm").write_bytes(head + body)
    g = read_ptm_file(tmp_path / "v11.ptm")
    np.testing.assert_array_equal(g.coeff_bytes, f.coeff_bytes)
    np.testing.assert_array_equal(g.rgb_bytes, f.rgb_bytes)


def test_convert_relight_lptm_web_to_ptm(shared_data, tmp_path):
    """relight-test/lptm (web, lrgb) → .ptm → read: the same renders (Relight's raw-byte base
    colour is kept as the PTM's RGB bytes)."""
    from rtiacq.export import read_model

    web = read_model(shared_data / "relight-outputs" / "relight-test" / "lptm")
    back = read_ptm(write_ptm(tmp_path / "c.ptm", web))
    for light in ([0, 0, 1.0], [0.6, -0.3, 0.742]):
        a = np.clip(render(web, np.array(light)), 0, 1)
        b = np.clip(render(back, np.array(light)), 0, 1)
        assert 10 * np.log10(1 / np.mean((a - b) ** 2)) > 45.0
