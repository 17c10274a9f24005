"""Registration plan, warps and resampling (calibration.register)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from calibration.register import (
    alignment_record,
    plan_registration,
    register_frame,
    warps_from_shifts,
)


def test_plan_thresholds_and_modes():
    still = np.array([[0, 0], [0.08, -0.05], [-0.1, 0.02]])
    assert not plan_registration(still).applied
    moved = np.vstack([still, [[0.4, 0.35]]])
    p = plan_registration(moved)
    assert p.applied and p.model == "translation" and "frame 4" in p.reason
    assert not plan_registration(moved, mode="off").applied
    assert plan_registration(still, mode="affine").model == "affine"
    with pytest.raises(ValueError):
        plan_registration(still, mode="rigid")


def test_warp_brings_frame_back_onto_frame_one():
    rng = np.random.default_rng(0)
    ref = cv2.GaussianBlur(rng.random((128, 160)).astype(np.float32), (0, 0), 3)
    du, dv = 3.4, -2.25
    m = np.float32([[1, 0, du], [0, 1, dv]])  # content moves by +(du, dv)
    frame = cv2.warpAffine(ref, m, (160, 128), flags=cv2.INTER_LANCZOS4,
                           borderMode=cv2.BORDER_REFLECT101)
    warp = warps_from_shifts(np.array([[0, 0], [du, dv]]))
    assert warp.shape == (2, 2, 3)
    np.testing.assert_allclose(warp[1], [[1, 0, -du], [0, 1, -dv]])
    back, valid = register_frame(frame, warp[1], return_mask=True)
    inner = (slice(10, -10), slice(10, -10))
    err = np.abs(back[inner] - ref[inner])
    assert err.max() < 2e-3 * float(ref.max())
    assert not valid[:, -1].any() and valid[20:-20, 20:-20].all()
    assert back.dtype == frame.dtype and back.max() <= frame.max()


def test_register_keeps_integer_dtype():
    img = (np.arange(64 * 64, dtype=np.uint16).reshape(64, 64) % 4000)
    out = register_frame(img, warps_from_shifts(np.array([[1.0, 0.0]]))[0])
    assert out.dtype == np.uint16
    np.testing.assert_array_equal(out[:, :-2], img[:, 1:-1])


def test_alignment_record_follows_interfaces():
    s = np.array([[0, 0], [0.6, -0.2]])
    rec = alignment_record(s, plan_registration(s))
    assert set(rec) == {"measured_drift_px", "applied", "model", "reason", "warps"}
    assert rec["applied"] and rec["warps"][1] == [[1.0, 0.0, -0.6], [0.0, 1.0, 0.2]]
    rec = alignment_record(s * 0.1, plan_registration(s * 0.1))
    assert not rec["applied"] and rec["warps"] is None and rec["measured_drift_px"][1] == [0.06, -0.02]
