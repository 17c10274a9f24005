"""The Fresnel-ramp rim model against analytic discs (calibration/rim_profile.py)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from calibration.circle import fit_circle, radial_edge_points
from calibration.rim_profile import fresnel_edge_points, rim_model
from calibration.spheres import fresnel_rim

CENTRE = (70.3, 68.8)


def _disc(radius_px: float, sigma_px: float, *, ramp: bool, body: float = 0.02,
          back: float = 0.4, size: int = 140, sub: int = 4, seed: int = 0) -> np.ndarray:
    """A sphere's silhouette image: ``body`` inside, ``back`` outside, with (``ramp``) the
    Fresnel ramp S(u) = (1 − √(1 − u²))^5 from one to the other; supersampled ``sub``×,
    blurred by a Gaussian of ``sigma_px`` and given 0.3 % noise."""
    n = size * sub
    c = (np.arange(n) + 0.5) / sub - 0.5
    uu, vv = np.meshgrid(c, c)
    u = np.hypot(uu - CENTRE[0], vv - CENTRE[1]) / radius_px
    inside = u < 1.0
    s = (1.0 - np.sqrt(1.0 - np.clip(u, 0, 1) ** 2)) ** 5 if ramp else 0.0
    img = np.where(inside, body + (back - body) * s, back)
    img = cv2.GaussianBlur(img, (0, 0), sigma_px * sub)
    img = img.reshape(size, sub, size, sub).mean(axis=(1, 3))
    return img + np.random.default_rng(seed).normal(0.0, 0.003 * back, img.shape)


@pytest.mark.parametrize(("radius", "sigma"), [(50.0, 0.7), (50.0, 1.5), (30.0, 1.0),
                                               (60.0, 2.2)])
def test_fresnel_rim_is_found_where_the_steepest_edge_is_not(radius, sigma):
    img = _disc(radius, sigma, ramp=True)
    assert rim_model(img, CENTRE, radius - 0.5).model == "fresnel"
    pts, _ = fresnel_edge_points(img, CENTRE, radius - 0.5)
    fit = fit_circle(pts)
    steep = fit_circle(radial_edge_points(img, CENTRE, radius, search=0.05)[0])
    print(f"r {radius} σ {sigma}: fresnel {fit.radius_px - radius:+.3f} px, "
          f"steepest edge {steep.radius_px - radius:+.3f} px")
    assert abs(fit.radius_px - radius) <= 0.1
    assert np.hypot(fit.center_px[0] - CENTRE[0], fit.center_px[1] - CENTRE[1]) <= 0.05
    assert steep.radius_px - radius <= -0.25          # the bias this model removes


def test_a_step_rim_stays_the_steepest_edge():
    img = _disc(50.0, 0.9, ramp=False)
    m = rim_model(img, CENTRE, 50.0)
    assert m.model == "edge" and m.residual_ratio > 1.5
    assert fresnel_rim(img, CENTRE, 50.0) is None


def test_no_ramp_is_fitted_against_a_dark_background():
    img = _disc(50.0, 0.9, ramp=True, body=0.3, back=0.05)
    m = rim_model(img, CENTRE, 50.0)
    assert m.model == "edge" and m.contrast < 1.0
