"""Quantisation rules and the row-band streaming of the writers."""

from __future__ import annotations

import functools

import numpy as np
from _export_models import make
from hypothesis import given, settings
from hypothesis import strategies as st

import rtiacq.export.ptm as ptm_mod
import rtiacq.export.rti as rti_mod
import rtiacq.export.web as web_mod
from rtiacq.export._quant import (
    dequantise_ptm,
    ptm_scale_bias,
    quantise_ptm,
    row_bands,
)


@settings(max_examples=200, deadline=None)
@given(st.floats(-500, 500), st.floats(0.01, 800))
def test_ptm_scale_bias_covers_the_range(lo, width):
    hi = lo + width
    scale, bias = ptm_scale_bias(np.array([lo]), np.array([hi]))
    assert 0 <= bias[0] <= 255
    assert (0 - bias[0]) * scale[0] <= lo + 1e-9 * abs(lo) + 1e-9
    assert (255 - bias[0]) * scale[0] >= hi - 1e-9 * abs(hi) - 1e-9
    v = np.linspace(lo, hi, 101)[:, None]
    back = dequantise_ptm(quantise_ptm(v, scale, bias), scale, bias)
    assert np.all(np.abs(back - v) <= scale[0] / 2 * (1 + 1e-6) + 1e-4)


def test_row_bands_cover_every_row_once():
    for h, per_row in ((1, 10), (37, 10**6), (1000, 3)):
        rows = [r for b in row_bands(h, per_row, budget_mb=1.0) for r in range(b.start, b.stop)]
        assert rows == list(range(h))


def test_streamed_writers_equal_single_band(monkeypatch):
    """With one-row bands the writers produce the same bytes as with one band."""
    m_ptm, m_hsh, m_rbf = make("ptm", size=(31, 17)), make("hsh", size=(31, 17)), make("rbf")
    ref = (ptm_mod.encode_ptm_file(ptm_mod.model_to_ptm(m_ptm)), rti_mod.encode_rti(m_hsh),
           web_mod.encode_web(m_rbf, range_quantile=1.0)[1])
    tiny = functools.partial(row_bands, budget_mb=1e-6)
    for mod in (ptm_mod, rti_mod, web_mod):
        monkeypatch.setattr(mod, "row_bands", tiny)
    got = (ptm_mod.encode_ptm_file(ptm_mod.model_to_ptm(m_ptm)), rti_mod.encode_rti(m_hsh),
           web_mod.encode_web(m_rbf, range_quantile=1.0)[1])
    assert got[0] == ref[0] and got[1] == ref[1]
    np.testing.assert_array_equal(got[2], ref[2])
