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


def _near_dome(rng, separation_px=600.0, radius_px=700.0, n=48):
    """Two spheres under a near dome (radius ~1.2× their separation): their rays' origins
    and directions (2, n, 3), which differ by tens of degrees yet meet at the LEDs."""
    az = rng.uniform(0, 2 * np.pi, n)
    el = np.radians(rng.uniform(15, 85, n))
    leds = radius_px * np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                                        np.sin(el)])
    origins = np.stack([np.broadcast_to([x, 0.0, 40.0], (n, 3))
                        for x in (-separation_px / 2, separation_px / 2)])
    d = leds[None] - origins
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    return origins, np.stack([_noisy(d[0], 0.3, rng), _noisy(d[1], 0.3, rng)])


def _random_upper(rng, n):
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.3
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_near_dome_spheres_whose_rays_meet_are_kept_beside_a_glint():
    """Under a dome this near the two spheres' directions differ by more than the angle
    rule allows, so without their rays no two candidates agree and nothing is rejected;
    their rays meet at the LEDs (within 0.5°), the glint's miss by far more than
    MEET_DEG, and it alone goes."""
    from calibration.vet import MEET_DEG, pairwise_meet_deg

    rng = np.random.default_rng(7)
    origins, dirs = _near_dome(rng)
    n = dirs.shape[1]
    glint_o = np.broadcast_to([0.0, 250.0, 30.0], (1, n, 3))
    all_o = np.concatenate([origins, glint_o])
    all_d = np.concatenate([dirs, _random_upper(rng, n)[None]])
    med, _ = pairwise_median_angle_deg(all_d)
    assert med[0, 1] > 25.0
    meet = pairwise_meet_deg(all_o, all_d)
    assert meet[0, 1] < 0.5 and meet[0, 2] > 5 * MEET_DEG and meet[1, 2] > 5 * MEET_DEG
    assert vet_candidates(all_d)[0].all()
    keep, reasons = vet_candidates(all_d, origins=all_o)
    assert keep.tolist() == [True, True, False]
    assert "rays miss theirs" in reasons[2]


def _lambertian_stack(lights, rng, size=(48, 64)):
    """(N, h, w) linear images of a matte relief (random smooth normals, albedo 0.5–1)."""
    import cv2

    h, w = size
    slope = np.stack([cv2.GaussianBlur(rng.normal(0, 1.5, size), (0, 0), 3) for _ in "xy"])
    nrm = np.dstack([-slope[0], -slope[1], np.ones(size)])
    nrm /= np.linalg.norm(nrm, axis=2, keepdims=True)
    albedo = rng.uniform(0.5, 1.0, size)
    return np.clip(np.einsum("nk,hwk->nhw", lights, nrm), 0, None) * albedo


def test_the_candidate_whose_lights_explain_the_shading_is_kept():
    """A sphere and a glossy facet's glints (no two agree, and their rays miss): the
    sphere's lights explain the relief's shading, the glint's do not, and the glint goes.
    Where the shading cannot tell the two apart, both are kept."""
    from calibration.vet import SHADING_RATIO, shading_residuals

    rng = np.random.default_rng(8)
    true = synthrti_ring_directions()
    stack = _lambertian_stack(true, rng)
    glint = _random_upper(rng, len(true))
    dirs = np.stack([_noisy(true, 0.3, rng), glint])
    discs = [(5.0, 5.0, 4.0), (55.0, 40.0, 5.0)]
    sh = shading_residuals(stack, discs, dirs)
    assert sh[0] < 0.02 and sh[0] <= 0.1 * sh[1]
    keep, reasons = vet_candidates(dirs, shading=sh)
    assert keep.tolist() == [True, False]
    assert "shading" in reasons[1]
    keep, _ = vet_candidates(dirs, shading=np.array([1.0, 1.0 / SHADING_RATIO - 0.1]))
    assert keep.all()


def test_a_lone_candidate_lit_in_few_frames_is_rejected():
    """Alone, there is no other candidate to compare coverage with: a highlight in fewer
    than MIN_LIT_SHARE of all frames is not a sphere's (a relief's vein crossing: 11 of 48)."""
    from calibration.vet import MIN_LIT_SHARE

    rng = np.random.default_rng(9)
    d = _noisy(synthrti_ring_directions(), 0.3, rng)
    n = len(d)
    few = d.copy()
    few[int(MIN_LIT_SHARE * n) - 1:] = np.nan
    keep, reasons = vet_candidates(few[None])
    assert keep.tolist() == [False] and "best candidate" not in reasons[0]
    most = d.copy()
    most[int(np.ceil(MIN_LIT_SHARE * n)) + 1:] = np.nan
    assert vet_candidates(most[None])[0].tolist() == [True]
