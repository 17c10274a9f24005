import json
import warnings

import numpy as np
import pytest

from rtiacq.core.errors import FormatError, RtiacqWarning
from rtiacq.core.geometry import angle_between_deg
from rtiacq.core.relight_project import fit_circle, read_relight_project


def test_real_legacy_project(shared_data):
    p = shared_data / "simplertidome/marble_one_sphere/.relight"
    with pytest.warns(RtiacqWarning, match="sphere 1 is empty"):
        proj = read_relight_project(p)
    assert proj.schema == "legacy" and proj.image_size_px == (2592, 1728)
    assert len(proj.images) == 40 and not any(skip for _, _, skip in proj.images)
    assert proj.images[0][0] == "006_00_capt0000.jpg"
    assert len(proj.spheres) == 1  # the empty second sphere is dropped
    s = proj.spheres[0]
    assert s.center_px == pytest.approx((1251.7602, 870.7544), abs=1e-3)
    assert s.radius_px == pytest.approx(325.2858, abs=1e-3)
    assert s.highlights_px.shape == (40, 2) and np.all(np.isfinite(s.highlights_px))
    # the stored fit is the circle through the border points (float32 precision)
    c, r = fit_circle(s.border_px)
    assert np.hypot(c[0] - s.center_px[0], c[1] - s.center_px[1]) < 1e-3
    assert abs(r - s.radius_px) < 1e-3
    # per-image directions equal the sphere's (the empty sphere contributes nothing)
    d = proj.directions()
    assert np.max(angle_between_deg(d, s.directions)) < 1e-5
    assert proj.folder == p.parent


def test_real_project_agrees_with_relight_output(shared_data):
    base = shared_data / "simplertidome/marble_one_sphere"
    info = json.loads((base / "output/info.json").read_text())
    lights = np.array(info["lights"], dtype=np.float64).reshape(-1, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RtiacqWarning)
        proj = read_relight_project(base / ".relight")
    assert np.max(np.abs(proj.directions() - lights)) < 6e-4  # info.json has 3 decimals


def test_current_schema(tmp_path):
    border = [[100 + 50 * np.cos(t), 200 + 50 * np.sin(t)] for t in (0.1, 1.7, 3.0, 4.4, 5.5)]
    doc = {
        "application": "RelightLab", "version": "2024.1", "width": 640, "height": 480,
        "folder": "imgs",
        "images": [{"filename": f"a{i}.jpg", "skip": i == 2, "visible": i != 1}
                   for i in range(3)],
        "dome": {"directions": [{"x": 0, "y": 0, "z": 1}, {"x": 0.6, "y": 0, "z": 0.8}],
                 "lightConfiguration": "directional"},
        "spheres": [{"border": border, "center": [0, 0], "radius": 50.0,
                     "lights": [[110, 190], [0, 0], [120, 205]],
                     "directions": [[0, 0, 1], [0, 0, 0], [0, 0.6, 0.8]]}],
        "whitess": [{"x": 1}],
    }
    p = tmp_path / "p.relight"
    p.write_text(json.dumps(doc))
    with pytest.warns(RtiacqWarning, match="whitess"):
        proj = read_relight_project(p)
    assert proj.schema == "current" and proj.folder == tmp_path / "imgs"
    s = proj.spheres[0]
    assert s.center_px == pytest.approx((100, 200), abs=1e-2)  # refitted from border
    assert s.radius_px == pytest.approx(50, abs=1e-2)
    assert np.isnan(s.highlights_px[1]).all() and np.isnan(s.directions[1]).all()
    names = [n for n, _, _ in proj.images]
    assert names == ["a0.jpg", "a1.jpg", "a2.jpg"] and proj.images[2][2] is True
    assert proj.hidden == ["a1.jpg"]
    assert np.allclose(proj.images[1][1], [0.6, 0, 0.8])
    # dome.directions runs out: image 2 takes the sphere mean
    assert np.allclose(proj.images[2][1], [0, 0.6, 0.8])


def test_bad_project(tmp_path):
    p = tmp_path / "bad.relight"
    p.write_text("{ nope")
    with pytest.raises(FormatError):
        read_relight_project(p)
    p.write_text('{"width": 3}')
    with pytest.raises(FormatError, match="not a Relight project"):
        read_relight_project(p)
