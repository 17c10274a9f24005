"""The native-integer fast path of the linear fitters gives the general path's results."""

from __future__ import annotations

import numpy as np
import pytest

from rtiacq.core.mlic import MLIC
from rtiacq.fit.fitting import FitOptions, fit_model
from rtiacq.fit.lights import FitLights
from rtiacq.fit.native import native_scale, ordered_map


class _General:
    """The same stack without ``native_band``: the fitters take the general float path."""

    def __init__(self, mlic: MLIC) -> None:
        self._m = mlic
        self.size_px = mlic.size_px
        self.dtype = mlic.dtype

    def bands(self, rows=None, *, space="linear"):
        return self._m.bands(rows, space=space)


def _stack(dome49: np.ndarray, *, budget_mb: float, seed: int = 3) -> MLIC:
    rng = np.random.default_rng(seed)
    h, w = 70, 53          # rows not a multiple of the band height
    n = np.stack([rng.normal(0, 0.3, (h, w)), rng.normal(0, 0.3, (h, w)),
                  np.ones((h, w))], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    alb = rng.uniform(0.2, 0.9, (h, w, 3))
    shade = np.clip(np.einsum("hwc,nc->nhw", n, dome49), 0, None)
    px = np.clip(np.round(255 * (alb[None] * shade[..., None]) ** (1 / 2.2)), 0, 255)
    return MLIC.from_arrays(px.astype(np.uint8), dome49, encoding="srgb",
                            memory_budget_mb=budget_mb)


@pytest.mark.parametrize("budget_mb", [512.0, 0.01], ids=["in-memory", "on-disk"])
@pytest.mark.parametrize("model", ["ptm", "hsh3", "rbf"])
def test_fast_path_equals_general_path(dome49, model: str, budget_mb: float) -> None:
    mlic = _stack(dome49, budget_mb=budget_mb)
    try:
        assert mlic.on_disk == (budget_mb < 1)
        lights = FitLights(mlic.directions)
        assert native_scale(mlic, lights, "srgb") == pytest.approx(1 / 255)
        assert native_scale(_General(mlic), lights, "srgb") is None
        opts = FitOptions(budget_mb=0.05)   # several bands in the general path too
        fast = fit_model(mlic, lights, model, opts)
        slow = fit_model(_General(mlic), lights, model, opts)
        assert fast.coeffs.shape == slow.coeffs.shape
        if model == "rbf":   # pass 1 sums the same pixels in another order
            np.testing.assert_allclose(fast.basis, slow.basis, atol=2e-5)
            np.testing.assert_allclose(fast.mean, slow.mean, atol=2e-5)
        # float32 GEMMs in a different order: agreement to float32 rounding
        np.testing.assert_allclose(fast.coeffs, slow.coeffs, rtol=0,
                                   atol=2e-4 if model == "rbf" else 2e-5)
        # residual RMS from a row subsample: same order of magnitude, small and positive
        assert 0 < fast.residual_rms < 0.1
        assert fast.residual_rms == pytest.approx(slow.residual_rms, rel=0.5)
    finally:
        mlic.close()


def test_fast_path_residual_is_exact_on_sampled_rows(dome49) -> None:
    """PTM residual of the fast path equals the residual recomputed from the coefficients on
    the rows it samples (every 64th)."""
    from rtiacq.fit.basis import ptm_basis

    mlic = _stack(dome49, budget_mb=512.0)
    m = fit_model(mlic, FitLights(mlic.directions), "ptm")
    B = ptm_basis(mlic.directions, 6)
    rows = np.arange(0, mlic.size_px[1], 64)
    obs = np.stack([mlic.frame(i, space="srgb")[rows] for i in range(mlic.n_frames)])
    pred = np.einsum("nk,hwkc->nhwc", B, np.asarray(m.coeffs, np.float64)[rows])
    rms = float(np.sqrt(np.mean((obs - pred) ** 2)))
    assert m.residual_rms == pytest.approx(rms, rel=1e-4)


def test_fast_path_linear_space_of_srgb_frames_uses_general_path(dome49) -> None:
    mlic = _stack(dome49, budget_mb=512.0)
    assert native_scale(mlic, FitLights(mlic.directions), "linear") is None


def test_ordered_map_keeps_order_and_raises() -> None:
    assert list(ordered_map(lambda x: x * x, range(50), threads=3, ahead=4)) == [
        x * x for x in range(50)]

    def bad(x):
        if x == 7:
            raise ValueError("seven")
        return x

    with pytest.raises(ValueError, match="seven"):
        list(ordered_map(bad, range(20), threads=2))
