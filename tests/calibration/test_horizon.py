"""Unit checks of calibration.horizon: a circle that is a mirror sphere's reflected horizon,
not its rim, puts the low lights below the horizon."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.circle import fit_circle_kasa
from calibration.horizon import horizon_fractions, rim_of_horizon


class _Scan:
    """The things of a StackScan that the horizon test reads."""

    scale = 1
    size_px = (512, 512)

    @staticmethod
    def to_full(uv):
        return np.asarray(uv, np.float64)

    @staticmethod
    def to_reduced(uv):
        return np.asarray(uv, np.float64)


def _ring_trail(radius_px: float, elevations_deg, centre=(256.0, 256.0)) -> np.ndarray:
    """The highlight spots (u, v, frame) of a mirror sphere of ``radius_px`` under lights
    at those elevations, eight azimuths each, orthographic camera."""
    rows, k = [], 0
    for e in elevations_deg:
        rho = radius_px * np.sin(np.radians(90.0 - e) / 2.0)
        for a in np.radians(np.arange(0, 360, 45) + 10 * e):
            rows.append((centre[0] + rho * np.cos(a), centre[1] + rho * np.sin(a), k))
            k += 1
    return np.array(rows, np.float64)


def test_the_mirrored_horizon_puts_the_low_lights_below_it():
    trail = _ring_trail(60.0, [10, 20, 35, 50, 70, 90])
    c = np.array([256.0, 256.0])
    assert horizon_fractions(_Scan(), trail, c, 60.0, None) == (0.0, 0.0)
    # the horizon circle r/√2: the 10° and 20° rings (16 of 48 frames) fall below it
    # (at −41° and −18°; the 35° ring comes out at +8°)
    low, _outside = horizon_fractions(_Scan(), trail, c, 60.0 / np.sqrt(2.0), None)
    assert low == pytest.approx(16 / 48)


def _traced_rim_and_horizon(f_px: float, size_px, centre_mm, radius_mm: float):
    """Rim and mirrored horizon of a sphere resting on the plane z = -distance, traced ray
    by ray through a pinhole camera at the origin looking down -z (independently of
    calibration.reflection), from 96 boundary points: the rim's centre and its semi-axis
    across the radial direction (u, v, r), the horizon's fitted circle (u, v, r)."""
    pp = ((size_px[0] - 1) / 2.0, (size_px[1] - 1) / 2.0)
    c = np.asarray(centre_mm, np.float64)
    cu, cv = pp[0] + f_px * c[0] / -c[2], pp[1] - f_px * c[1] / -c[2]
    phi = np.linspace(0, 2 * np.pi, 96, endpoint=False)
    t = np.arange(0.0, 3.0 * f_px * radius_mm / -c[2], 0.005)
    u = cu + t[:, None] * np.cos(phi)
    v = cv + t[:, None] * np.sin(phi)
    d = np.stack([(u - pp[0]) / f_px, -(v - pp[1]) / f_px, -np.ones_like(u)], axis=-1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    b = np.sum(d * c, axis=-1)
    disc = b * b - (np.sum(c * c) - radius_mm ** 2)
    hit = disc >= 0
    s = b - np.sqrt(np.where(hit, disc, 0.0))
    n = (s[..., None] * d - c) / radius_mm
    refl_z = d[..., 2] - 2 * np.sum(d * n, axis=-1) * n[..., 2]
    rim_k = hit.sum(axis=0) - 1  # rays hit from the centre out to the rim
    hor_k = np.argmax(hit & (refl_z < 0), axis=0)
    cols = np.arange(len(phi))
    rim_pts = np.column_stack([u[rim_k, cols], v[rim_k, cols]])
    hor = fit_circle_kasa(np.column_stack([u[hor_k, cols], v[hor_k, cols]]))
    ru, rv, _r = fit_circle_kasa(rim_pts)
    # off axis the rim is an ellipse, longer radially: its semi-axis across the radius
    radial = np.array([ru - pp[0], rv - pp[1]])
    radial = radial / np.linalg.norm(radial) if np.linalg.norm(radial) > 1e-9 else [1, 0]
    across = (rim_pts - [ru, rv]) @ np.array([-radial[1], radial[0]])
    return (ru, rv, 0.5 * (across.max() - across.min())), hor


@pytest.mark.parametrize("f_mm, offset, tol", [(85.0, (0.0, 0.0), 0.003),
                                               (85.0, (0.45, -0.45), 0.006),
                                               (50.0, (-0.3, 0.1), 0.01),
                                               (35.0, (0.45, 0.45), 0.035)])
def test_rim_of_horizon_matches_a_traced_sphere(f_mm, offset, tol):
    """A pinhole camera over a mirror sphere: the rim the camera model puts outside the
    traced horizon lies within ``tol`` of the radius of the traced rim (its centre, its
    semi-axis across the radial direction). Exact on the axis; 33° off it (a 35 mm lens,
    the frame's corner) 2.8 % (the model places the sphere on the ray through the rim's
    centre): a start for the rim's own fit, which searches ±15 %."""
    size_px = (640, 640)
    f_px = f_mm / 36.0 * size_px[0]
    field_mm = 240.0  # the frame's width on the plane; the sphere 4 % of it across
    distance_mm = field_mm * f_mm / 36.0
    radius_mm = 0.04 * field_mm
    centre = (offset[0] * field_mm, offset[1] * field_mm, -distance_mm + radius_mm)
    (ru, rv, rr), (hu, hv, hr) = _traced_rim_and_horizon(f_px, size_px, centre, radius_mm)
    assert hr / rr < 0.8  # the horizon is well inside the rim
    scan = _Scan()
    scan.size_px, scan.offset_px = size_px, np.zeros(2)
    c, r = rim_of_horizon(scan, np.array([hu, hv]), hr, f_px)
    assert abs(r - rr) <= tol * rr
    assert np.hypot(c[0] - ru, c[1] - rv) <= tol * rr


def test_one_stray_frame_is_allowed_where_the_rim_outside_holds_it():
    """A relief's glint mirrored on the ring between horizon and rim is the only spot of
    one frame: 1 of 39 frames outside the horizon circle still makes it a horizon, 2 do
    not; the rim found outside must then hold every frame (a glass ball's second
    highlight 2.5 r out keeps its inner circle), and may put that one frame's light below
    the plane."""
    from calibration.horizon import clears_horizon, holds_trail, is_mirrored_horizon

    assert is_mirrored_horizon(0.5, 1 / 39, 39)
    assert not is_mirrored_horizon(0.5, 2 / 39, 39)
    assert not is_mirrored_horizon(0.1, 0.0, 39)
    assert holds_trail(0.0) and not holds_trail(1 / 38)
    assert clears_horizon(1 / 39, 39) and not clears_horizon(2 / 39, 39)
