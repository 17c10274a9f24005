"""``rtiacq calibrate``'s one-line alignment summary."""

from __future__ import annotations

from rtiacq.cli.calibrate import _alignment_summary


def test_alignment_summary_says_how_the_frames_were_registered():
    drift = [[0.0, 0.0], [3.0, 4.0], [0.1, 0.0]]
    assert _alignment_summary({"measured_drift_px": None, "reason": "--align off"}) == \
        "--align off"
    assert _alignment_summary({"measured_drift_px": drift, "applied": False}) == \
        "not registered (largest measured drift 5.00 px)"
    assert _alignment_summary({"measured_drift_px": drift, "applied": True,
                               "model": "translation"}) == \
        "registered by translation (largest drift 5.00 px)"
    line = _alignment_summary({"measured_drift_px": drift, "applied": True, "model": "affine",
                               "roll_deg": [0.0, -0.125, 0.05], "scale": [1.0, 1.002, 0.999]})
    assert "similarity" in line and "roll up to 0.125°" in line and "scale up to 0.200 %" in line
