"""`read_model` dispatch and `relight_web`."""

from __future__ import annotations

import numpy as np
import pytest
from _export_models import make

from rtiacq.core.errors import FormatError
from rtiacq.export import read_model, relight_web
from rtiacq.export.ptm import write_ptm
from rtiacq.export.rti import write_rti
from rtiacq.export.web import write_web


def test_dispatch_by_file(tmp_path):
    assert read_model(write_ptm(tmp_path / "a.ptm", make("ptm"))).model == "ptm"
    assert read_model(write_rti(tmp_path / "a.rti", make("hsh"))).model == "hsh"
    info = write_web(tmp_path / "w", make("bilinear"))
    assert read_model(info).model == "bilinear" and read_model(info.parent).model == "bilinear"


def test_dispatch_errors(tmp_path):
    (tmp_path / "x.tif").write_bytes(b"II*\0")
    (tmp_path / "empty").mkdir()
    for p, msg in ((tmp_path / "x.tif", "unknown model file type"),
                   (tmp_path / "empty", "no info.json"), (tmp_path / "gone.ptm", "not found")):
        with pytest.raises(FormatError, match=msg) as ei:
            read_model(p)
        assert str(p) in str(ei.value)


def test_relight_web_clips_to_display_range(tmp_path):
    m = make("hsh")
    img = relight_web(write_web(tmp_path / "w", m), np.array([0.0, 0.0, 1.0]))
    assert img.dtype == np.float32 and img.shape == (30, 40, 3)
    assert img.min() >= 0.0 and img.max() <= 1.0
    np.testing.assert_allclose(relight_web(m, np.array([0, 0, 1.0])),
                               np.clip(relight_web(m, np.array([0, 0, 2.0])), 0, 1))
