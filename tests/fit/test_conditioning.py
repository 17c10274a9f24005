"""Light sets that cannot support a model are refused with the reason (CALIBRATION.md §7)."""

from __future__ import annotations

import numpy as np
import pytest

from rtiacq.core.errors import FitError
from rtiacq.core.geometry import direction_from_angles
from rtiacq.core.mlic import MLIC
from rtiacq.fit.basis import hsh_basis, ptm_basis
from rtiacq.fit.conditioning import check_design, conditioning_of
from rtiacq.fit.fitting import fit_model
from rtiacq.fit.lights import FitLights


def _ring(elev_deg: float, n: int) -> np.ndarray:
    az = np.arange(n) * 360.0 / n
    return np.asarray(direction_from_angles(az, np.full(n, elev_deg)), np.float64)


def test_documented_condition_numbers(dome49) -> None:
    """CALIBRATION.md §7.1: SynthRTI dome κ PTM 5.27, HSH 4/9/16 1.08/1.44/3.03."""
    assert conditioning_of(ptm_basis(dome49)).kappa == pytest.approx(5.27, abs=0.02)
    for t, k in ((4, 1.08), (9, 1.44), (16, 3.03)):
        assert conditioning_of(hsh_basis(dome49, t)).kappa == pytest.approx(k, abs=0.02)


def test_too_few_lights() -> None:
    L = _ring(40, 5)
    with pytest.raises(FitError, match="at least 9 lights"):
        check_design("hsh 9 terms", hsh_basis(L, 9), L)


def test_single_ring_is_rank_deficient() -> None:
    L = _ring(30, 12)
    with pytest.raises(FitError, match="supports only"):
        check_design("ptm 6 terms", ptm_basis(L), L)
    with pytest.raises(FitError, match="elevation"):
        check_design("hsh 9 terms", hsh_basis(L, 9), L)


def test_narrow_cone_is_refused() -> None:
    L = np.concatenate([_ring(85, 8), _ring(80, 8), [[0, 0, 1.0]]])
    with pytest.raises(FitError, match="narrow cone"):
        check_design("ptm 6 terms", ptm_basis(L), L)


def test_ill_conditioned_hsh16_on_high_lights_is_refused(dome49) -> None:
    """Elevation ≥ 50° only: HSH 16 κ ≈ 2.6·10⁶ (table §7.1) → refused; HSH 9 (κ 188) fits."""
    high = dome49[np.degrees(np.arcsin(dome49[:, 2])) >= 49.9]
    X = np.full((len(high), 3, 3, 3), 0.5, np.float32)
    st = MLIC.from_arrays(X, None, encoding="srgb")
    with pytest.raises(FitError, match="supports only 13 of 16 terms"):
        fit_model(st, FitLights(high), "hsh4")
    # rounded to 4 decimals as in SynthRTI's dirs.lp, the design is full rank but κ ~ 10⁶
    rounded = np.round(high, 4)
    with pytest.raises(FitError, match="ill-conditioned"):
        fit_model(st, FitLights(rounded), "hsh4")
    with pytest.warns(UserWarning, match="poorly conditioned"):
        m = fit_model(st, FitLights(high), "hsh3")
    assert m.conditioning.kappa == pytest.approx(188, rel=0.05)
