"""The camera-motion helper: the maps it returns are the motion it applied."""

from __future__ import annotations

import cv2
import numpy as np

from simulators.scene.camera_motion import move_camera, registration_error_px, similarity


def test_moved_frames_follow_their_maps(tmp_path):
    rng = np.random.default_rng(0)
    base = cv2.GaussianBlur(rng.random((96, 128)).astype(np.float32), (0, 0), 2.0)
    base = 0.2 + 0.6 * (base - base.min()) / (base.max() - base.min())
    src = tmp_path / "frames"
    src.mkdir()
    for i in range(3):
        cv2.imwrite(str(src / f"f{i}.png"), np.rint(base * 65535).astype(np.uint16))
    (tmp_path / "lights.lp").write_text("3\nf0.png 0 0 1\nf1.png 0 0 1\nf2.png 0 0 1\n")
    maps = move_camera(src, tmp_path / "out", roll_deg=0.5, scale_pct=0.5, shift_px=2.0)
    assert (tmp_path / "out" / "lights.lp").is_file()
    assert np.allclose(maps[0], np.eye(2, 3))
    # a moved frame, resampled back by the inverse of its map, is the original
    moved = cv2.imread(str(tmp_path / "out" / "f2.png"), cv2.IMREAD_UNCHANGED) / 65535.0
    back = cv2.warpAffine(moved.astype(np.float32), cv2.invertAffineTransform(maps[2]),
                          (128, 96), flags=cv2.INTER_CUBIC)
    assert np.abs(back - base)[10:-10, 10:-10].max() < 0.01
    inverse = np.stack([cv2.invertAffineTransform(m) for m in maps])
    assert registration_error_px(inverse, maps, [[0, 0], [127, 95]]).max() < 1e-9


def test_similarity_about_its_centre():
    m = similarity(90.0, 2.0, (1.0, 0.0), (10.0, 10.0))
    assert np.allclose(m @ [10.0, 10.0, 1.0], [11.0, 10.0])
    assert np.allclose(m @ [11.0, 10.0, 1.0], [11.0, 12.0])  # +u turns to +v (v down)
