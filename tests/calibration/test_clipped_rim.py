"""Which frames clip the background beside a rim (calibration.clipped_rim)."""

from __future__ import annotations

import numpy as np
from _scenes import DISC_CENTRE as CENTRE
from _scenes import DISC_RADIUS as RADIUS
from _scenes import disc_stack

from calibration.clipped_rim import MIN_UNCLIPPED_SHARE, unclipped_frames


def test_unclipped_frames_leave_out_those_clipped_beside_the_rim():
    native = disc_stack([2500.0] * 16 + [2.0e5] * 4)[..., 0]
    free = unclipped_frames(native, CENTRE, RADIUS, 65000)
    assert free is not None and free.tolist() == list(range(16))
    # nothing clipped: nothing to leave out
    assert unclipped_frames(native[:16], CENTRE, RADIUS, 65000) is None
    # too few unclipped frames left to read a rim on
    few = int(np.ceil(MIN_UNCLIPPED_SHARE * 20)) - 1
    mixed = disc_stack([2500.0] * few + [2.0e5] * (20 - few))[..., 0]
    assert unclipped_frames(mixed, CENTRE, RADIUS, 65000) is None
