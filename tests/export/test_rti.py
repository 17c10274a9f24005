"""`.rti` (HSH) writer ↔ reader, relight-cli's sample with its documented defect, refusals."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from _export_models import make

from rtiacq.core.errors import ExportError, FormatError
from rtiacq.export.rti import encode_rti, read_rti, write_rti
from rtiacq.export.web import read_web
from rtiacq.fit.render import render


def _psnr(a, b):
    return float(10 * np.log10(1.0 / np.mean((np.asarray(a, float) - b) ** 2)))


@pytest.mark.parametrize("terms", [4, 9])
def test_round_trip_within_half_step_and_byte_exact(tmp_path, terms):
    m = make("hsh", terms=terms, size=(33, 21))
    path = write_rti(tmp_path / "m.rti", m)
    back = read_rti(path)
    assert back.n_terms == terms and back.size_px == (33, 21)
    half = np.asarray(back.info["scale"]) / 255.0 / 2.0
    err = np.abs(back.coeffs.astype(np.float64) - m.coeffs)
    assert np.all(err <= half[None, None, :, None] * (1 + 1e-4) + 1e-6)
    assert encode_rti(back) == path.read_bytes()  # lossless: re-encoding gives the same bytes
    head = path.read_bytes()[:40].split(b"\n")
    assert head[:4] == [b"#HSH1.2", b"3", b"33 21 3", f"{terms} 2 1".encode()]


def test_rows_top_down(tmp_path):
    m = make("hsh", size=(6, 4))
    c = np.zeros_like(m.coeffs)
    c[0, :, 0, 0] = 1.0  # top row, term 0, red
    data = write_rti(tmp_path / "m.rti", replace(m, coeffs=c)).read_bytes()
    px = np.frombuffer(data[-6 * 4 * 27:], np.uint8).reshape(4, 6, 3, 9)
    assert np.all(px[0, :, 0, 0] == 255) and np.all(px[1:, :, 0, 0] == 0)


def test_16_terms_refused(tmp_path):
    with pytest.raises(ExportError, match="at most 9 terms"):
        write_rti(tmp_path / "m.rti", make("hsh", terms=16))
    with pytest.raises(ExportError, match="refit with --fit-space srgb"):
        write_rti(tmp_path / "m.rti", make("hsh", fit_space="linear"))
    assert not list(tmp_path.iterdir())


def test_relight_cli_sample_and_its_defect(shared_data):
    """The .rti written by relight-cli from relight-test/hsh: red is exact, green/blue offset.

    FORMATS.md §8: the converter wrote the red plane's scale/bias for all three channels, so a
    correct reader reproduces the web folder's red channel and shows green/blue offset by the
    documented amounts (≈33 dB at the zenith light, ≈24 dB for blue at a raking light).
    """
    rti = read_rti(shared_data / "rti" / "relight-test-hsh.rti")
    web = read_web(shared_data / "relight-outputs" / "relight-test" / "hsh")
    assert rti.n_terms == 9 and rti.size_px == (512, 512)
    web_same_clamp = replace(web, params={**web.params, "theta_clamp_rad": 0.04})
    for light in ([0, 0, 1.0], [0.7, 0, 0.714]):
        a = np.clip(render(rti, np.array(light)), 0, 1)
        b = np.clip(render(web_same_clamp, np.array(light)), 0, 1)
        assert _psnr(a[..., 0], b[..., 0]) > 50.0      # red: same bytes, same scale/bias
        assert _psnr(a[..., 2], b[..., 2]) < 36.0      # blue: the documented offset
    zen_g = _psnr(np.clip(render(rti, np.array([0, 0, 1.0])), 0, 1)[..., 1],
                  np.clip(render(web_same_clamp, np.array([0, 0, 1.0])), 0, 1)[..., 1])
    assert 30.0 < zen_g < 36.0


def test_bad_input(tmp_path):
    good = write_rti(tmp_path / "g.rti", make("hsh")).read_bytes()
    cases = {"magic.rti": b"#PTM1.2" + good[7:], "trunc.rti": good[:-10],
             "type.rti": good.replace(b"\n3\n", b"\n1\n", 1), "empty.rti": b""}
    for name, data in cases.items():
        p = tmp_path / name
        p.write_bytes(data)
        with pytest.raises(FormatError) as ei:
            read_rti(p)
        assert str(p) in str(ei.value) and "\n" not in str(ei.value)
