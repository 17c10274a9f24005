"""rtiacq.pipeline: fit_folder and build (plan with reasons, fit, export)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rtiacq.core.colour import linear_to_srgb
from rtiacq.core.dome import synthrti_ring_directions
from rtiacq.core.errors import FitError, InputError
from rtiacq.core.imagewrite import write_image
from rtiacq.core.lp import write_lp
from rtiacq.pipeline import build, exportable, fit_folder, parse_memory_mb, plan


def make_folder(folder, *, n_lp: int | None = None, h: int = 20, w: int = 24,
                lp_names: str | None = None):
    """49 Lambertian frames (8-bit PNG) of a tilted-plane bump with lights.lp."""
    L = np.asarray(synthrti_ring_directions(), np.float64)
    folder.mkdir(parents=True, exist_ok=True)
    v, u = np.mgrid[0:h, 0:w]
    n = np.stack([0.3 * np.sin(u / 4.0), 0.2 * np.cos(v / 5.0), np.ones((h, w))], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    names = []
    for i, d in enumerate(L):
        img = linear_to_srgb(np.clip(n @ d, 0, None)[..., None] * np.array([0.7, 0.5, 0.4]))
        names.append(f"image{i + 1:02d}.png")
        write_image(folder / names[-1], img.astype(np.float32))
    k = n_lp or len(L)
    lpn = [f"{lp_names}{i + 1:02d}.png" for i in range(k)] if lp_names else names[:k]
    write_lp(folder / "lights.lp", lpn, L[:k])
    return folder, n


def test_memory_sizes() -> None:
    assert parse_memory_mb("2G") == 2048
    assert parse_memory_mb("512M") == 512
    with pytest.raises(InputError):
        parse_memory_mb("lots")


def test_fit_folder_writes_model_with_input_record(tmp_path) -> None:
    src, _ = make_folder(tmp_path / "in")
    m = fit_folder(src, "ptm", tmp_path / "model")
    doc = json.loads((tmp_path / "model" / "model.json").read_text())
    assert doc["model"] == "ptm" and doc["size_px"] == [24, 20]
    assert len(doc["input"]["frames"]) == 49 and len(doc["input"]["frames"][0]["sha256"]) == 64
    assert 0 < m.residual_rms < 0.1   # PTM on Lambertian shading with attached shadows


def test_normals_from_folder_match_truth(tmp_path) -> None:
    src, n = make_folder(tmp_path / "in")
    m = fit_folder(src, "normals", tmp_path / "model", options=None)
    ang = np.degrees(np.arccos(np.clip(np.sum(m.normals * n, -1), -1, 1)))
    assert ang.mean() < 1.0   # 8-bit quantised frames


def test_plan_says_why() -> None:
    steps = plan("nowhere", lp="x.lp", models=["hsh3", "hsh4"], exports=["web", "ptm"])
    assert steps[0].name == "calibrate" and not steps[0].run and "x.lp" in steps[0].reason
    by = {s.name: s for s in steps}
    assert by["export hsh3 web"].run
    assert not by["export hsh4 web"].run and "9 HSH terms" in by["export hsh4 web"].reason
    assert not by["export hsh3 ptm"].run
    assert exportable("normals", "normals")[0]
    with pytest.raises(FitError):
        plan("nowhere", lp="x.lp", models=["ptm9"], exports=["web"])


def test_build_fits_and_exports(tmp_path) -> None:
    src, _ = make_folder(tmp_path / "in")
    lines = []
    res = build(src, tmp_path / "out", models=["hsh3", "lptm", "normals"],
                exports=["web", "ptm", "normals"], say=lines.append)
    assert any(line.startswith("skip calibrate") for line in lines)
    assert (tmp_path / "out" / "models" / "hsh3" / "model.json").is_file()
    assert (tmp_path / "out" / "export" / "hsh3" / "web" / "info.json").is_file()
    assert (tmp_path / "out" / "export" / "lptm" / "model.ptm").is_file()
    assert (tmp_path / "out" / "export" / "normals" / "normals.png").is_file()
    assert "hsh3" in res.exports and res.to_json()["steps"]


def test_mismatched_light_count_is_refused(tmp_path) -> None:
    src, _ = make_folder(tmp_path / "in", n_lp=40, lp_names="shot")
    with pytest.raises(InputError) as e:
        fit_folder(src, "ptm", tmp_path / "model")
    assert "\n" not in str(e.value)
    assert not (tmp_path / "model").exists()


@pytest.mark.slow
def test_build_calibrates_a_simulated_scene_without_lp(tmp_path) -> None:
    """No .lp next to the frames: build calibrates from the spheres, then fits and exports;
    the fitted normals match the simulator's truth in the object centre."""
    pytest.importorskip("simulators.scene")
    pytest.importorskip("calibration.entry")
    from simulators.scene import SceneConfig, simulate
    cfg = SceneConfig(size_px=(256, 256), lights="49", spheres=2, sphere_diameter_px=60,
                      material="stone", format="jpg", seed=3)
    simulate(cfg, tmp_path / "scene")
    lines = []
    res = build(tmp_path / "scene" / "frames", tmp_path / "out", models=["normals", "hsh3"],
                exports=["web", "normals"], say=lines.append)
    assert res.steps[0].run and "calibrate" in res.seconds
    assert (tmp_path / "out" / "calibration" / "lightfield.npz").is_file()
    from rtiacq.fit.model_folder import read_model_folder
    m = read_model_folder(res.models["normals"])
    truth = np.load(tmp_path / "scene" / "truth" / "normals.npy")
    sl = (slice(64, 192), slice(64, 192))
    ang = np.degrees(np.arccos(np.clip(np.sum(m.normals[sl] * truth[sl], -1), -1, 1)))
    assert float(np.mean(ang)) < 5.0
    assert (tmp_path / "out" / "export" / "hsh3" / "web" / "info.json").is_file()
