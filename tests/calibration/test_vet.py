"""Sphere candidates vetted by their highlights (calibration/vet.py)."""

from __future__ import annotations

import numpy as np

from calibration.vet import pairwise_median_angle_deg, vet_candidates
from rtiacq.core.dome import synthrti_ring_directions


def _noisy(d, sigma_deg, rng):
    out = d + rng.normal(0, np.radians(sigma_deg), d.shape)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def test_glint_candidate_with_few_frames_is_rejected():
    rng = np.random.default_rng(0)
    d = synthrti_ring_directions()
    n = len(d)
    glint = np.full((n, 3), np.nan)
    glint[:12] = _noisy(rng.normal(size=(12, 3)), 0, rng)
    dirs = np.stack([_noisy(d, 0.3, rng), glint, _noisy(d, 0.3, rng)])
    keep, reasons = vet_candidates(dirs)
    assert keep.tolist() == [True, False, True]
    assert "12 of 49" in reasons[1]
    assert reasons[0] is None and reasons[2] is None


def test_full_coverage_candidate_that_disagrees_is_rejected():
    rng = np.random.default_rng(1)
    d = synthrti_ring_directions()
    wrong = _noisy(np.roll(d, 7, axis=0), 0.3, rng)  # a highlight every frame, wrong geometry
    dirs = np.stack([_noisy(d, 0.3, rng), wrong, _noisy(d, 0.3, rng)])
    med, cnt = pairwise_median_angle_deg(dirs)
    assert med[0, 2] < 1.0 and med[0, 1] > 10.0 and cnt[0, 1] == len(d)
    keep, reasons = vet_candidates(dirs)
    assert keep.tolist() == [True, False, True]
    assert "disagree" in reasons[1]


def test_near_dome_spheres_that_differ_by_degrees_are_kept():
    rng = np.random.default_rng(2)
    d = synthrti_ring_directions()
    tilt = np.array([0.22, 0.0, 0.0])  # up to ~13° apart: spheres in the corners of a
    # near dome of radius 3× the field width
    other = d + tilt
    other /= np.linalg.norm(other, axis=1, keepdims=True)
    dirs = np.stack([_noisy(d, 0.3, rng), _noisy(other, 0.3, rng)])
    keep, _ = vet_candidates(dirs)
    assert keep.all()


def _below_in(d: np.ndarray, fraction: float, rng) -> np.ndarray:
    """Directions with that fraction of the frames' lights mirrored 10-40° below the
    horizon (a circle on the object reads them so)."""
    out = _noisy(d, 0.3, rng)
    k = rng.choice(len(d), int(round(fraction * len(d))), replace=False)
    z = -np.sin(np.radians(rng.uniform(10, 40, len(k))))
    xy = out[k, :2] / np.linalg.norm(out[k, :2], axis=1, keepdims=True)
    out[k] = np.column_stack([xy * np.sqrt(1 - z ** 2)[:, None], z])
    return out


def test_candidate_putting_lights_below_the_plane_is_rejected_beside_a_sphere():
    """Two candidates that disagree are both kept on their angles (a strongly near dome);
    one whose lights lie below the base plane in 40 % of its frames is not a sphere."""
    rng = np.random.default_rng(5)
    d = synthrti_ring_directions()
    ring = _below_in(np.roll(d, 11, axis=0), 0.4, rng)
    keep, reasons = vet_candidates(np.stack([_noisy(d, 0.3, rng), ring]))
    assert keep.tolist() == [True, False]
    assert "below the base plane in 41%" in reasons[1]


def test_below_the_plane_rejects_nothing_without_a_plausible_sphere():
    rng = np.random.default_rng(6)
    d = synthrti_ring_directions()
    alone = _below_in(d, 0.4, rng)
    assert vet_candidates(alone[None])[0].tolist() == [True]
    keep, _ = vet_candidates(np.stack([_below_in(d, 0.1, rng), _below_in(d, 0.4, rng)]))
    assert keep.all()  # 10 % below is not "none": no sphere to judge the other by
