import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from rtiacq.core.colour import linear_to_srgb, srgb_to_linear


def _dec(c: float) -> float:  # IEC 61966-2-1, written out independently
    return c / 12.92 if c <= 0.04045 else math.pow((c + 0.055) / 1.055, 2.4)


def _enc(c: float) -> float:
    return 12.92 * c if c <= 0.0031308 else 1.055 * math.pow(c, 1 / 2.4) - 0.055


def test_curve_matches_standard_to_1e6_incl_breakpoints():
    xs = np.concatenate([np.linspace(0, 1, 100001),
                         [0.04045, np.nextafter(0.04045, 1), np.nextafter(0.04045, 0),
                          0.0031308, np.nextafter(0.0031308, 1), np.nextafter(0.0031308, 0)]])
    dec = srgb_to_linear(xs)
    enc = linear_to_srgb(xs)
    ref_dec = np.array([_dec(float(c)) for c in xs])
    ref_enc = np.array([_enc(float(c)) for c in xs])
    assert np.max(np.abs(dec - ref_dec)) < 1e-6
    assert np.max(np.abs(enc - ref_enc)) < 1e-6
    # float32 too
    d32 = srgb_to_linear(xs.astype(np.float32))
    e32 = linear_to_srgb(xs.astype(np.float32))
    assert d32.dtype == np.float32 and e32.dtype == np.float32
    assert np.max(np.abs(d32 - ref_dec)) < 1e-6
    assert np.max(np.abs(e32 - ref_enc)) < 1e-6


def test_known_values():
    assert abs(float(srgb_to_linear(0.5)) - 0.21404114) < 1e-7
    assert abs(float(linear_to_srgb(0.5)) - 0.73535698) < 1e-7
    assert float(srgb_to_linear(0.0)) == 0.0 and abs(float(srgb_to_linear(1.0)) - 1) < 1e-12
    # the curve is continuous at the breakpoints to the precision of the standard's constants
    assert abs(0.04045 / 12.92 - ((0.04045 + 0.055) / 1.055) ** 2.4) < 1e-7


@given(st.floats(0, 1, allow_nan=False))
def test_round_trip(x):
    # the standard's constants leave a ~3e-8 gap at the breakpoint
    assert abs(float(linear_to_srgb(srgb_to_linear(x))) - x) < 1e-7
