import numpy as np
import pytest

from calibration.sphere_detect import cluttered, largest_spots
from calibration.spot_trails import linked_trails, lone_spot_trails

SHAPE = (480, 640)  # h, w
N_FRAMES = 48


def _sphere_trail(rng, centre, radius_px):
    """One highlight a frame, inside 0.7 of the radius (lights above 10°)."""
    r = 0.7 * radius_px * np.sqrt(rng.random(N_FRAMES))
    a = rng.uniform(0, 2 * np.pi, N_FRAMES)
    return np.column_stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a),
                            np.arange(N_FRAMES)])


def _clutter(rng, per_frame, spheres):
    """A glinting relief: ``per_frame`` spots a frame anywhere but on the spheres."""
    out = []
    for i in range(N_FRAMES):
        p = rng.uniform([0, 0], [SHAPE[1], SHAPE[0]], size=(3 * per_frame, 2))
        for c, r in spheres:
            p = p[np.hypot(p[:, 0] - c[0], p[:, 1] - c[1]) > r]
        out.append(np.column_stack([p[:per_frame], np.full(per_frame, i)]))
    return np.concatenate(out)


@pytest.mark.parametrize("per_frame", [40, 150, 400])
def test_lone_spots_find_spheres_in_a_glinting_relief(per_frame):
    rng = np.random.default_rng(per_frame)
    spheres = [((100.0, 90.0), 30.0), ((520.0, 380.0), 45.0)]
    trails = [_sphere_trail(rng, c, r) for c, r in spheres]
    spots = np.concatenate([*trails, _clutter(rng, per_frame, spheres)])
    spots = spots[np.argsort(spots[:, 2], kind="stable")]
    # linked, the largest 16 spots a frame join into one group across the frame
    largest = spots[np.concatenate([np.flatnonzero(spots[:, 2] == i)[:16]
                                    for i in range(N_FRAMES)])]
    assert max(len(g) for g in linked_trails(largest, SHAPE)) > 0.9 * len(largest)
    found = lone_spot_trails(spots, SHAPE, min_radius_px=7.5,
                             max_radius_px=0.2 * min(SHAPE), min_frames=36)
    assert len(found) == 2  # no trail on the relief
    for (c, _r), truth in zip(spheres, trails, strict=True):
        got = min(found, key=lambda t: np.hypot(*(np.median(t[:, :2], axis=0) - c)))
        held = {tuple(p) for p in got[:, :3]}
        assert sum(tuple(p) in held for p in truth) >= 0.8 * N_FRAMES
        assert len(got) <= 1.2 * N_FRAMES  # few of the relief's spots


def test_largest_spots_keeps_sixteen_a_frame_largest_first():
    rng = np.random.default_rng(1)
    blobs = []
    for i in range(3):
        areas = rng.permutation(np.arange(1, 31)) if i < 2 else np.arange(1, 6)
        order = np.argsort(-areas)
        blobs += [(float(a), 0.0, i, float(a)) for a in areas[order]]
    kept = largest_spots(np.asarray(blobs))
    assert [int((kept[:, 2] == i).sum()) for i in range(3)] == [16, 16, 5]
    assert kept[kept[:, 2] == 0, 0].min() == 15  # areas 30 … 15
    assert not cluttered(np.asarray(blobs), 3)
    many = np.column_stack([np.zeros(40 * 3), np.zeros(40 * 3), np.repeat(np.arange(3), 40),
                            np.ones(40 * 3)])
    assert cluttered(many, 3)
