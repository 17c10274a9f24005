"""Normal maps and albedo images (FORMATS.md §7)."""

from __future__ import annotations

import cv2
import numpy as np
from _export_models import make

from rtiacq.export.maps import (
    decode_normals,
    encode_normals,
    model_albedo,
    model_normals,
    read_normal_map,
    write_albedo,
    write_normal_map,
)


def _normals(h=20, w=30):
    yy, xx = np.mgrid[0:h, 0:w]
    n = np.stack([(xx - w / 2) / w, (h / 2 - yy) / h, np.ones((h, w))], -1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def _ang(a, b):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, -1)))


def test_encoding_rule_and_axes(tmp_path):
    n = np.array([[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [-1.0, 0, 0]]])
    assert encode_normals(n).tolist() == [[[255, 128, 128], [128, 255, 128], [128, 128, 255],
                                           [0, 128, 128]]]
    p = write_normal_map(tmp_path / "n.png", n)
    bgr = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    assert bgr[0, 1].tolist() == [128, 255, 128] and bgr[0, 0].tolist() == [128, 128, 255]


def test_round_trip_8_and_16_bit(tmp_path):
    n = _normals()
    for bits, tol in ((8, 0.5), (16, 0.003)):
        back = read_normal_map(write_normal_map(tmp_path / f"n{bits}.png", n, bits=bits))
        assert _ang(back, n).max() < tol


def test_synthrti_map_decodes_as_unit_normals(shared_data):
    p = shared_data / "synthrti" / "Single" / "Object1" / "material1" / "Dome" / "normals.png"
    n = read_normal_map(p)
    assert n.shape == (320, 320, 3)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-5)
    assert np.mean(n[..., 2]) > 0.95  # a nearly flat item facing the camera
    px = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)[..., ::-1]
    np.testing.assert_allclose(decode_normals(px), n, atol=1e-6)


def test_normals_from_rti_model_and_albedo(tmp_path):
    """A Lambertian PTM-like model built from known normals gives those normals back."""
    n = _normals()
    L = np.array([[0.3, 0.2, 0.93], [-0.5, 0.1, 0.86], [0.1, -0.6, 0.79], [0.0, 0.0, 1.0],
                  [0.6, 0.5, 0.62], [-0.4, -0.4, 0.82], [0.7, -0.1, 0.7]])
    L /= np.linalg.norm(L, axis=1, keepdims=True)
    from rtiacq.fit.base import Model
    from rtiacq.fit.basis import hsh_basis

    # a 16-term HSH least-squares fit of n·l over dense lights stands in for a fitted model
    dirs = np.random.default_rng(0).normal(size=(400, 3))
    dirs[:, 2] = np.abs(dirs[:, 2]) + 0.5
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    B = hsh_basis(dirs, 16)
    shade = np.maximum(n.reshape(-1, 3) @ dirs.T, 0)  # (P, 400)
    c, *_ = np.linalg.lstsq(B, shade.T, rcond=None)   # (16, P)
    coeffs = np.repeat(c.T.reshape(20, 30, 16, 1), 3, axis=-1).astype(np.float32) * 0.5
    m = Model("hsh", {"terms": 16}, coeffs, L, "srgb", (30, 20))
    est = model_normals(m)
    assert np.mean(_ang(est, n)) < 3.0
    alb, space = model_albedo(m)
    assert space == "srgb" and alb.shape == (20, 30, 3)
    p = write_albedo(tmp_path / "a.png", alb, fit_space=space)
    back = cv2.imread(str(p))[..., ::-1] / 255.0
    assert np.max(np.abs(back - np.clip(alb, 0, 1))) <= 0.5 / 255 + 1e-6


def test_albedo_of_linear_model_is_srgb_encoded(tmp_path):
    a = np.full((4, 5, 3), 0.2)
    back = cv2.imread(str(write_albedo(tmp_path / "a.png", a, fit_space="linear")))
    assert abs(int(back[0, 0, 0]) - 124) <= 1  # sRGB(0.2) = 0.4845 → 124
    assert make("ptm").coeffs is not None
