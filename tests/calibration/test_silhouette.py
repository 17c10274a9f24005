"""The sphere's cone from its rim rays under a pinhole camera."""

import numpy as np
import pytest

from calibration.silhouette import fit_cone


def _rim(theta, alpha, psi, f_px, size_px, n=360, noise_px=0.0, seed=0):
    """Image points of the rays grazing a sphere seen at ``theta`` off axis (azimuth ``psi``
    in the image), angular radius ``alpha``; and where its centre's ray meets the image."""
    w = np.array([np.sin(theta) * np.cos(psi), np.sin(theta) * np.sin(psi), np.cos(theta)])
    u1 = np.cross(w, [0.0, 0.0, 1.0]) if theta > 1e-9 else np.array([1.0, 0.0, 0.0])
    u1 /= np.linalg.norm(u1)
    u2 = np.cross(w, u1)
    phi = np.linspace(0, 2 * np.pi, n, endpoint=False)
    d = (np.cos(alpha) * w[None] + np.sin(alpha) * (np.cos(phi)[:, None] * u1
                                                    + np.sin(phi)[:, None] * u2))
    cu, cv = (size_px[0] - 1) / 2, (size_px[1] - 1) / 2
    # camera looks along -z with v down: image (u, v) = (c_u + f x/z, c_v - f y/z)
    pts = np.column_stack([cu + f_px * d[:, 0] / d[:, 2], cv - f_px * d[:, 1] / d[:, 2]])
    pts += np.random.default_rng(seed).normal(0, noise_px, pts.shape) if noise_px else 0
    axis = (cu + f_px * w[0] / w[2], cv - f_px * w[1] / w[2])
    return pts, axis


@pytest.mark.parametrize("theta_deg", [0.0, 10.0, 30.0])
def test_cone_from_exact_rim(theta_deg):
    f, size = 800.0, (1000, 800)
    pts, axis = _rim(np.radians(theta_deg), np.radians(3.0), np.radians(35.0), f, size,
                     noise_px=0.1)
    # start from the circle a fit would give: the centroid and the mean distance to it
    c0 = pts.mean(axis=0)
    r0 = float(np.mean(np.hypot(*(pts - c0).T)))
    cone = fit_cone(pts, size, f, tuple(c0), r0)
    assert np.hypot(cone.axis_px[0] - axis[0], cone.axis_px[1] - axis[1]) <= 0.05
    assert np.degrees(cone.half_angle_rad) == pytest.approx(3.0, abs=0.002)
    assert cone.rms_px <= 0.15
