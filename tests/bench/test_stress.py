import json
from types import SimpleNamespace

import numpy as np
import pytest

from rtiacq.bench.stress import main, random_scene, score, summary, visible_circle_px
from simulators.scene.config import validate


def test_random_scenes_are_valid_and_repeatable():
    cfgs = [random_scene(2, k) for k in range(200)]
    for cfg in cfgs:
        validate(cfg)
    assert cfgs[7] == random_scene(2, 7) and cfgs[7] != random_scene(3, 7)
    kinds = {c.sphere_kind for c in cfgs}
    assert kinds == {"black", "chrome"}
    assert any(c.near_radius for c in cfgs) and any(c.near_radius is None for c in cfgs)
    assert any(c.focal_mm for c in cfgs) and any(c.drift_px for c in cfgs)
    assert min(c.spheres for c in cfgs) == 1 and max(c.spheres for c in cfgs) == 4


def _rotated(d: np.ndarray, angle_deg: float) -> np.ndarray:
    """Each direction turned by ``angle_deg`` (about an axis across it)."""
    a = np.radians(angle_deg)
    axis = np.cross(d, [0.0, 1.0, 0.0])
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return d * np.cos(a) + np.cross(axis, d) * np.sin(a)


def test_score_measures_a_known_error():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(30, 3))
    d[:, 2] = np.abs(d[:, 2]) + 0.3
    d[:5, 2] = 0.05 * np.linalg.norm(d[:5, :2], axis=1)  # grazing (about 3°): left out of the score
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    truth = {"lights": {"kind": "directional", "leds": [{"direction": x.tolist()} for x in d]},
             "spheres": [{"center_px": [100.0, 100.0], "radius_px": 40.0,
                          "directions": d.tolist()},
                         {"center_px": [400.0, 100.0], "radius_px": 40.0,
                          "directions": d.tolist()}]}
    off = _rotated(d, 2.0)
    off[:5] = _rotated(d[:5], 20.0)
    res = SimpleNamespace(
        spheres=[SimpleNamespace(center_px=(101.0, 99.0), radius_px=40.25)],
        sphere_directions=off[None], lights=SimpleNamespace(directions=off),
        model=SimpleNamespace(chosen="directional"))
    row = score(res, truth)
    elev = np.degrees(np.arcsin(d[:, 2]))
    assert (elev < 10).sum() == 5
    assert row["spheres"] == "1/2" and not row["all_found"]
    assert row["centre_err_px"] == pytest.approx(np.sqrt(2), abs=1e-3)
    assert row["radius_err_px"] == pytest.approx(0.25)
    assert row["mean_deg"] == pytest.approx(2.0, abs=1e-6)
    assert row["fused_max_deg"] == pytest.approx(2.0, abs=1e-6)
    s = summary([row, {**row, "spheres": "2/2", "all_found": True, "mean_deg": 0.3,
                       "max_deg": 1.0}])
    assert s["all_found"] == 1 and s["within_0.5_2"] == 1 and s["model_right"] == "1/1"


def test_stress_runs_one_scene(tmp_path, capsys):
    out = tmp_path / "rows.jsonl"
    assert main(["--scenes", "1", "--first", "5", "--size", "320x320", "--keep",
                 str(tmp_path / "scenes"), "--jsonl", str(out), "--json"]) == 0
    rows = [json.loads(x) for x in out.read_text().splitlines()]
    assert rows[0]["scene"] == "2_5" and rows[0]["config"]["size_px"] == [320, 320]
    assert rows[-1]["summary"]["scenes"] == 1
    assert (tmp_path / "scenes" / "2_5" / "truth" / "truth.json").is_file()
    # kept scenes are calibrated again without rendering
    assert main(["--scenes", "1", "--first", "5", "--size", "320x320", "--keep",
                 str(tmp_path / "scenes"), "--json"]) == 0
    again = json.loads(capsys.readouterr().out.strip().splitlines()[-2])
    assert again["ratio_to_render"] is None
    assert again.get("mean_deg") == rows[0].get("mean_deg")


def test_a_pinhole_spheres_visible_circle():
    """On the optical axis the outline is the circle of radius f·tan α (α the sphere's
    angular radius: the camera is ``distance_mm`` above the plane the sphere rests on),
    larger than f·sin α; off axis it is an ellipse
    stretched radially, so its fitted circle is larger still and sits farther out than
    the centre's projection."""
    f, d, r = 2000.0, 300.0, 20.0
    truth = {"camera": {"model": "perspective", "focal_px": f, "distance_mm": d},
             "size_px": [1001, 1001]}
    on = {"center_px": [500.0, 500.0], "radius_px": f * r / d, "center_mm": [0.0, 0.0, r]}
    (cu, cv), rad = visible_circle_px(on, truth)
    alpha = np.arcsin(r / (d - r))
    assert (cu, cv) == pytest.approx((500.0, 500.0), abs=1e-6)
    assert rad == pytest.approx(f * np.tan(alpha), rel=1e-6)
    # 60 mm off axis: the centre projects to 500 + f·60/(d - r) on the plane's side
    x = 60.0
    off = {"center_px": [500.0 + f * x / (d - r), 500.0], "radius_px": f * r / d,
           "center_mm": [x, 0.0, r]}
    (ou, ov), orad = visible_circle_px(off, truth)
    assert orad > rad and ou > off["center_px"][0] and ov == pytest.approx(500.0, abs=1e-6)
    assert visible_circle_px(on, {"camera": {"model": "orthographic"}}) == (
        (500.0, 500.0), on["radius_px"])
