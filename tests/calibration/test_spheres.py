"""Rim fitting on synthetic stacks: the frames that clip the background beside a rim."""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import DISC_CENTRE as CENTRE
from _scenes import DISC_RADIUS as RADIUS
from _scenes import disc_stack

from calibration.scan import scan_frames
from calibration.spheres import refine_sphere


@pytest.mark.parametrize("bright", [1.0e5, 1.5e5])
def test_rim_read_without_the_frames_that_clip_it(bright):
    """A dark background (the median shows the rim with too little contrast, so the mean
    is read) and 4 frames of 20 whose background clips at 1.5× and 2.3× full scale: their
    step ends early, on the disc's side, and they dominate the mean. Measured on every
    frame: radius −0.26 px and −0.52 px; without the clipped frames +0.05 px, centre
    0.01 px off."""
    native = disc_stack([2500.0] * 16 + [bright] * 4)
    scan = scan_frames(lambda i: native[i], len(native), encoding="linear")
    s = refine_sphere(scan, (CENTRE[0] + 1.0, CENTRE[1] - 1.0), RADIUS * 1.05)
    assert s.unclipped
    assert abs(s.radius_px - RADIUS) <= 0.08
    assert np.hypot(s.center_px[0] - CENTRE[0], s.center_px[1] - CENTRE[1]) <= 0.05
