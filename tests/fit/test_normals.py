"""Photometric stereo: plain, trimmed and μ−σ robust fits (CALIBRATION.md §4)."""

from __future__ import annotations

import numpy as np
import pytest

from rtiacq.core.colour import linear_to_srgb
from rtiacq.core.mlic import MLIC
from rtiacq.fit.lights import FitLights
from rtiacq.fit.normals import fit_normals


def _angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1, 1)))


def _hemisphere_normals(h: int = 12, w: int = 12) -> np.ndarray:
    v, u = np.mgrid[0:h, 0:w]
    x = (u - (w - 1) / 2) / w
    y = -(v - (h - 1) / 2) / h
    n = np.stack([x, y, np.ones_like(x)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def test_plain_ls_recovers_lambertian_normals(dome49) -> None:
    n = _hemisphere_normals()
    alb = np.array([0.6, 0.4, 0.3])
    lin = np.clip(np.einsum("nc,hwc->nhw", dome49, n), 0, None)[..., None] * alb
    # only lights lit everywhere: plain LS is exact on unshadowed samples
    lit = np.all(np.einsum("nc,hwc->nhw", dome49, n) > 0, axis=(1, 2))
    st = MLIC.from_arrays(lin[lit].astype(np.float32), None, encoding="linear")
    m = fit_normals(st, FitLights(dome49[lit]), robust="none")
    assert _angles_deg(m.normals, n).max() < 0.05
    np.testing.assert_allclose(m.albedo, np.broadcast_to(alb, m.albedo.shape), atol=1e-4)


def test_robust_fit_drops_shadows_and_highlights(dome49) -> None:
    n = _hemisphere_normals()
    ndl = np.einsum("nc,hwc->nhw", dome49, n)
    lin = np.clip(ndl, 0, None)[..., None] * np.array([0.5, 0.5, 0.5])
    h = np.einsum("nc,c->n", dome49 + np.array([0, 0, 1.0]), [0, 0, 1.0])  # noqa: F841
    # specular spikes on the brightest samples, cast shadows on a few raking ones
    rng = np.random.default_rng(0)
    spec = (ndl > 0.9) & (rng.random(ndl.shape) < 0.5)
    lin[spec] = 1.0
    shadow = (dome49[:, 2] < 0.2)[:, None, None] & (rng.random(ndl.shape) < 0.4)
    lin[shadow] *= 0.1
    st = MLIC.from_arrays(linear_to_srgb(lin).astype(np.float32), None, encoding="srgb")
    errs = {}
    for r in ("none", "trim", "mu-sigma"):
        m = fit_normals(st, FitLights(dome49), robust=r)
        errs[r] = float(_angles_deg(m.normals, n).mean())
    assert errs["mu-sigma"] < 0.5 * errs["none"], errs
    assert errs["mu-sigma"] < 2.0, errs


def _synth_normals(shared_data, item: str):
    from rtiacq.export.maps import read_normal_map
    from rtiacq.pipeline import open_stack
    root = shared_data / "synthrti" / item / "Dome"
    return open_stack(root), read_normal_map(root / "normals.png").astype(np.float64)


def test_synthrti_single_robust_within_1_2_deg(shared_data) -> None:
    """Acceptance: robust fit ≤ 1.2° mean on Single/Object1/material1; the plain trimmed LS
    fit reproduces the documented 1.44° anchor (FORMATS.md §7.1)."""
    (mlic, lights), gt = _synth_normals(shared_data, "Single/Object1/material1")
    with mlic:
        robust = fit_normals(mlic, lights, robust="mu-sigma")
        trim = fit_normals(mlic, lights, robust="trim")
    e_robust = float(_angles_deg(robust.normals, gt).mean())
    e_trim = float(_angles_deg(trim.normals, gt).mean())
    assert e_robust <= 1.2
    assert e_trim == pytest.approx(1.44, abs=0.03)


def test_unknown_robust_option_is_refused(dome49) -> None:
    from rtiacq.core.errors import FitError
    st = MLIC.from_arrays(np.full((49, 2, 2, 3), 0.5, np.float32), None, encoding="srgb")
    with pytest.raises(FitError, match="robust"):
        fit_normals(st, FitLights(dome49), robust="huber")


def test_per_pixel_lights_and_intensity(dome49, tilted_lights) -> None:
    """Near lights: directions and intensity vary over the image; PS uses them per pixel."""
    from rtiacq.core.lightfield import LightField
    from rtiacq.fit.lights import interp_grid_rows

    H = W = 12
    g = np.array([0.0, 5.5, 11.0])
    k = (0.8 + 0.4 * np.random.default_rng(1).random((49, 3, 3))).astype(np.float32)
    lf, pd = tilted_lights(g, 0.1, H, W, intensity=k)
    kk = interp_grid_rows(k, g, g, 0, H, W)
    n = _hemisphere_normals(H, W)
    ndl = np.einsum("nhwc,hwc->nhw", pd, n)
    lit = np.all(ndl > 0.05, axis=(1, 2))
    lin = (kk * np.clip(ndl, 0, None))[..., None] * np.array([0.5, 0.4, 0.3]) * 0.8
    sub = LightField(frames=[f for f, keep in zip(lf.frames, lit, strict=True) if keep],
                     grid_u=g, grid_v=g, directions=lf.directions[lit],
                     intensity=lf.intensity[lit])
    st = MLIC.from_arrays(lin[lit].astype(np.float32), None, encoding="linear")
    m = fit_normals(st, FitLights(dome49[lit], sub), robust="none")
    assert m.per_pixel_lights
    assert _angles_deg(m.normals, n).max() < 0.1
    m0 = fit_normals(st, FitLights(dome49[lit]), robust="none")
    assert _angles_deg(m0.normals, n).mean() > 1.0
