"""Rim fitting on synthetic stacks: the frames that clip the background beside a rim."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.clipped_rim import MIN_UNCLIPPED_SHARE, unclipped_frames
from calibration.scan import scan_frames
from calibration.spheres import refine_sphere

CENTRE = (60.3, 58.7)
RADIUS = 30.0


def _disc_stack(levels: list[float], *, size: int = 120, sigma_px: float = 0.7,
                disc: float = 1000.0) -> np.ndarray:
    """(N, size, size, 3) uint16 linear frames: a dark disc (level ``disc``) on a flat
    background at each of ``levels`` (clipped at 65535), its edge blurred by a Gaussian."""
    from scipy.special import erf

    yy, xx = np.mgrid[0:size, 0:size].astype(np.float64)
    rho = np.hypot(xx - CENTRE[0], yy - CENTRE[1]) - RADIUS
    outside = 0.5 * (1.0 + erf(rho / (np.sqrt(2.0) * sigma_px)))
    frames = [np.clip(disc + (b - disc) * outside, 0, 65535) for b in levels]
    return np.repeat(np.round(np.array(frames))[..., None], 3, axis=-1).astype(np.uint16)


def test_unclipped_frames_leave_out_those_clipped_beside_the_rim():
    native = _disc_stack([2500.0] * 16 + [2.0e5] * 4)[..., 0]
    free = unclipped_frames(native, CENTRE, RADIUS, 65000)
    assert free is not None and free.tolist() == list(range(16))
    # nothing clipped: nothing to leave out
    assert unclipped_frames(native[:16], CENTRE, RADIUS, 65000) is None
    # too few unclipped frames left to read a rim on
    few = int(np.ceil(MIN_UNCLIPPED_SHARE * 20)) - 1
    mixed = _disc_stack([2500.0] * few + [2.0e5] * (20 - few))[..., 0]
    assert unclipped_frames(mixed, CENTRE, RADIUS, 65000) is None


@pytest.mark.parametrize("bright", [1.0e5, 1.5e5])
def test_rim_read_without_the_frames_that_clip_it(bright):
    """A dark background (the median shows the rim with too little contrast, so the mean
    is read) and 4 frames of 20 whose background clips at 1.5× and 2.3× full scale: their
    step ends early, on the disc's side, and they dominate the mean. Measured on every
    frame: radius −0.26 px and −0.52 px; without the clipped frames +0.05 px, centre
    0.01 px off."""
    native = _disc_stack([2500.0] * 16 + [bright] * 4)
    scan = scan_frames(lambda i: native[i], len(native), encoding="linear")
    s = refine_sphere(scan, (CENTRE[0] + 1.0, CENTRE[1] - 1.0), RADIUS * 1.05)
    assert s.unclipped
    assert abs(s.radius_px - RADIUS) <= 0.08
    assert np.hypot(s.center_px[0] - CENTRE[0], s.center_px[1] - CENTRE[1]) <= 0.05
