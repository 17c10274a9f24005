"""The Fresnel-ramp rim model against analytic discs (calibration/rim_profile.py)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calibration.circle import fit_circle, radial_edge_points
from calibration.rim_profile import (
    fresnel_edge_points,
    fresnel_rim,
    fresnel_shifted_points,
    rim_model,
)

CENTRE = (70.3, 68.8)


def _disc(radius_px: float, sigma_px: float, *, ramp: bool, body: float = 0.02,
          back: float = 0.4, size: int = 140, sub: int = 4, seed: int = 0,
          centre=CENTRE) -> np.ndarray:
    """A sphere's silhouette image: ``body`` inside, ``back`` outside, with (``ramp``) the
    Fresnel ramp S(u) = (1 − √(1 − u²))^5 from one to the other; supersampled ``sub``×,
    blurred by a Gaussian of ``sigma_px`` and given 0.3 % noise."""
    n = size * sub
    c = (np.arange(n) + 0.5) / sub - 0.5
    uu, vv = np.meshgrid(c, c)
    u = np.hypot(uu - centre[0], vv - centre[1]) / radius_px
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


@pytest.mark.parametrize(("radius", "sigma"), [(50.0, 0.7), (30.0, 1.0), (22.0, 0.8)])
def test_steepest_edge_moved_out_by_one_fresnel_offset(radius, sigma):
    """The steepest edge lies 0.14-0.43 px inside these discs; moved out along its rays by
    one offset (the rays' median), it is the silhouette: measured radius errors +0.002,
    −0.037 and −0.041 px, the centre where the edge's is."""
    img = _disc(radius, sigma, ramp=True)
    pts, _ = radial_edge_points(img, CENTRE, radius, search=0.05)
    moved = fresnel_shifted_points(img, CENTRE, radius, pts)
    step = np.hypot(*(moved - CENTRE).T) - np.hypot(*(pts - CENTRE).T)
    assert np.ptp(step) < 1e-9 and step[0] > 0.05          # one offset, outwards
    edge, fit = fit_circle(pts), fit_circle(moved)
    assert abs(fit.radius_px - radius) <= 0.06 and edge.radius_px - radius <= -0.1
    assert np.hypot(*np.subtract(fit.center_px, edge.center_px)) < 1e-6


def test_a_step_rim_stays_the_steepest_edge():
    img = _disc(50.0, 0.9, ramp=False)
    m = rim_model(img, CENTRE, 50.0)
    assert m.model == "edge" and m.residual_ratio > 1.5
    assert fresnel_rim(img, CENTRE, 50.0) is None


def test_no_ramp_is_fitted_against_a_dark_background():
    img = _disc(50.0, 0.9, ramp=True, body=0.3, back=0.05)
    m = rim_model(img, CENTRE, 50.0)
    assert m.model == "edge" and m.contrast < 1.0


@settings(max_examples=12, deadline=None)
@given(radius=st.floats(20.0, 60.0), sigma=st.floats(0.5, 1.5), body=st.floats(0.0, 0.08),
       back=st.floats(0.2, 0.8), du=st.floats(-0.5, 0.5), dv=st.floats(-0.5, 0.5),
       ramp=st.booleans(), seed=st.integers(0, 99))
def test_rim_model_tells_ramp_from_step_and_places_the_rim(radius, sigma, body, back, du, dv,
                                                           ramp, seed):
    """Over radii 20-60 px, blurs 0.5-1.5 px and contrasts ≥ 2.5: the model is told right,
    and the circle through the chosen rim is within 0.15 px of the truth. (Beyond a blur
    of about r/10 the two profiles cannot be told apart: r 20 px, σ 2 px gives ratios of
    1.05 for both; the Fresnel fit of a step then reads +0.3 px, the edge of a ramp −0.05.)"""
    centre = (70.0 + du, 70.0 + dv)
    img = _disc(radius, sigma, ramp=ramp, body=body, back=back, seed=seed, centre=centre)
    start = (70.0, 70.0)
    m = rim_model(img, start, radius)
    assert m.model == ("fresnel" if ramp else "edge"), m
    if ramp:
        fit = fresnel_rim(img, start, radius)
    else:
        fit = fit_circle(radial_edge_points(img, start, radius, search=0.15)[0])
        fit = fit_circle(radial_edge_points(img, fit.center_px, fit.radius_px, search=0.05)[0])
    assert abs(fit.radius_px - radius) <= 0.15
    assert np.hypot(fit.center_px[0] - centre[0], fit.center_px[1] - centre[1]) <= 0.1
