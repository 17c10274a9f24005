import json
import warnings

import numpy as np
import pytest

from rtiacq.core.errors import InputError, RtiacqWarning
from rtiacq.core.imagewrite import write_image
from rtiacq.core.inputs import find_input
from rtiacq.core.lightfield import LightField, write_lightfield
from rtiacq.core.lp import write_lp


def _img(path, w=24, h=16, value=100, dtype=np.uint8):
    write_image(path, np.full((h, w, 3), value, dtype))


def _dirs(n):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([0.5 * np.cos(t), 0.5 * np.sin(t), np.full(n, np.sqrt(0.75))], 1)


def _quiet(fn, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RtiacqWarning)
        return fn(*a, **kw)


def test_frames_subfolder_and_lp_preference(tmp_path):
    (tmp_path / "frames").mkdir()
    for i in range(3):
        _img(tmp_path / "frames" / f"image{i + 1:02d}.png")
    write_lp(tmp_path / "lights.lp", [f"frames/image{i:02d}.png" for i in (3, 1, 2)], _dirs(3))
    write_lp(tmp_path / "dirs.lp", ["a.png", "b.png", "c.png"], _dirs(3))
    s = find_input(tmp_path)
    assert s.folder == tmp_path / "frames" and s.lp_path == tmp_path / "lights.lp"
    assert s.matched_by == "name" and s.names == ["image03.png", "image01.png", "image02.png"]
    assert np.allclose(s.directions, _dirs(3), atol=1e-6)
    assert s.size_px == (24, 16) and s.encoding == "srgb"
    # dirs.lp next, then the only *.lp
    (tmp_path / "lights.lp").unlink()
    assert _quiet(find_input, tmp_path).lp_path.name == "dirs.lp"


def test_only_lp_and_several_lp(tmp_path):
    for i in range(2):
        _img(tmp_path / f"img{i}.jpg")
    write_lp(tmp_path / "x.lp", ["img0.jpg", "img1.jpg"], _dirs(2))
    assert find_input(tmp_path).lp_path.name == "x.lp"
    write_lp(tmp_path / "y.lp", ["img0.jpg", "img1.jpg"], _dirs(2))
    with pytest.raises(InputError) as ei:
        find_input(tmp_path)
    assert "x.lp" in str(ei.value) and "y.lp" in str(ei.value)
    assert find_input(tmp_path, lp=tmp_path / "y.lp").lp_path.name == "y.lp"


def test_name_matching_case_folders_extension(tmp_path):
    for i in range(3):
        _img(tmp_path / f"Image{i}.PNG")
    write_lp(tmp_path / "a.lp", [f"C:\\caps\\IMAGE{i}.jpg" for i in (2, 0, 1)], _dirs(3))
    s = _quiet(find_input, tmp_path)
    assert s.matched_by == "name" and s.names == ["Image2.PNG", "Image0.PNG", "Image1.PNG"]


def test_order_matching_warns(tmp_path):
    for i in range(3):
        _img(tmp_path / f"shot_{i}.jpg")
    write_lp(tmp_path / "dirs.lp", ["a.jpg", "b.jpg", "c.jpg"], _dirs(3))
    with pytest.warns(RtiacqWarning, match="sorted order"):
        s = find_input(tmp_path)
    assert s.matched_by == "order" and s.names == ["shot_0.jpg", "shot_1.jpg", "shot_2.jpg"]


def test_lp_that_does_not_fit_names_file_and_line(tmp_path):
    for i in range(3):
        _img(tmp_path / f"image{i}.jpg")
    write_lp(tmp_path / "dirs.lp", ["image0.jpg", "image1.jpg", "nope.jpg", "image2.jpg"],
             _dirs(4))
    with pytest.raises(InputError) as ei:
        _quiet(find_input, tmp_path)
    e = ei.value
    assert e.path.endswith("dirs.lp") and e.line == 4 and "nope.jpg" in str(e)
    assert "\n" not in str(e)


def test_mismatched_frame_sizes_named(tmp_path):
    for i in range(4):
        _img(tmp_path / f"image{i}.jpg", w=30 if i == 2 else 24)
    write_lp(tmp_path / "dirs.lp", [f"image{i}.jpg" for i in range(4)], _dirs(4))
    with pytest.raises(InputError) as ei:
        find_input(tmp_path)
    msg = str(ei.value)
    assert "mismatched frame sizes" in msg and "image2.jpg (30x16)" in msg
    assert "image0.jpg" not in msg


def test_without_lp_largest_group(tmp_path):
    for i in range(5):
        _img(tmp_path / f"f{i}.jpg")
    _img(tmp_path / "sphere_0.png", w=8, h=8)
    _img(tmp_path / "f9.jpg", w=40)
    s = find_input(tmp_path)
    assert s.lp_path is None and s.directions is None and s.matched_by is None
    assert len(s.frame_paths) == 5 and {p.name for p in s.ignored} == {"sphere_0.png", "f9.jpg"}
    # no group of two thirds: error naming the odd ones
    for i in range(3):
        _img(tmp_path / f"g{i}.jpg", w=50)
    with pytest.raises(InputError, match="mismatched frame sizes"):
        find_input(tmp_path)


def test_no_images(tmp_path):
    with pytest.raises(InputError, match="no images"):
        find_input(tmp_path)
    with pytest.raises(InputError, match="not found"):
        find_input(tmp_path / "missing")


def test_16bit_encoding(tmp_path):
    for i in range(2):
        _img(tmp_path / f"a{i}.png", value=40000, dtype=np.uint16)
    assert find_input(tmp_path).encoding == "linear"
    assert find_input(tmp_path, space="srgb").encoding == "srgb"


def test_calibration_folder_supplies_lights_and_lightfield(tmp_path):
    src = tmp_path / "shots"
    src.mkdir()
    for i in range(3):
        _img(src / f"image{i}.jpg")
    write_lp(src / "dirs.lp", [f"image{i}.jpg" for i in range(3)], _dirs(3))
    cal = tmp_path / "cal"
    cal.mkdir()
    d2 = _dirs(3)[::-1].copy()
    write_lp(cal / "lights.lp", [f"image{i}.jpg" for i in range(3)], d2)
    write_lightfield(cal / "lightfield.npz",
                     LightField.constant([f"image{i}.jpg" for i in range(3)], d2, (24, 16)))
    (cal / "calibration.json").write_text(json.dumps(
        {"format_version": "1.0", "input": {"folder": "../shots", "frames": []},
         "stack": {"written": False}}))
    s = find_input(cal)
    assert s.lp_path == cal / "lights.lp" and s.lightfield_path == cal / "lightfield.npz"
    # frames calibration found no light for are skipped with a warning
    _img(src / "image9.jpg")
    (cal / "calibration.json").write_text(json.dumps(
        {"format_version": "1.0", "input": {"folder": "../shots", "frames": []},
         "stack": {"written": False}, "no_light": ["image9.jpg"]}))
    with pytest.warns(RtiacqWarning, match="skipping 1 frame"):
        s9 = find_input(cal)
    assert "image9.jpg" not in s9.names and len(s9.frame_paths) == 3
    assert np.allclose(s.directions, d2, atol=1e-6) and s.calibration is not None
    # a changed frame is detected through the checksums
    import hashlib
    digest = hashlib.sha256(b"other").hexdigest()
    (cal / "calibration.json").write_text(json.dumps(
        {"format_version": "1.0", "input": {"folder": "../shots", "frames": [
            {"name": "image1.jpg", "sha256": digest}]}, "stack": {"written": False}}))
    with pytest.raises(InputError, match="changed since calibration"):
        find_input(cal)


# ------------------------------------------------------------------ real sets

def test_realrti_item12(shared_data):
    s = _quiet(find_input, shared_data / "realrti/item12")
    assert len(s.frame_paths) == 47 and s.matched_by == "name"
    assert s.names[0] == "image00.jpg" and s.names[-1] == "image46.jpg"
    assert s.lp is not None and any("48 entries" in m.text for m in s.lp.warnings())
    assert s.size_px == (500, 500) and s.directions.shape == (47, 3)


def test_neuralrti_icon(shared_data):
    s = _quiet(find_input, shared_data / "neuralrti-icon/exampledataset")
    assert len(s.frame_paths) == 72 and s.matched_by == "name" and s.size_px == (402, 395)


def test_synthrti_ignores_normals(shared_data):
    s = _quiet(find_input, shared_data / "synthrti/Single/Object1/material1/Dome")
    assert len(s.frame_paths) == 49 and s.matched_by == "name"
    assert [p.name for p in s.ignored] == ["normals.png"]


def test_simplertidome_sphere_crop_ignored(shared_data):
    s = find_input(shared_data / "simplertidome/marble_one_sphere")
    assert len(s.frame_paths) == 40 and s.lp_path is None
    assert [p.name for p in s.ignored] == ["sphere_0.png"] and s.size_px == (2592, 1728)


def test_band_lp_in_session_folder(tmp_path):
    (tmp_path / "frames").mkdir()
    for b in ("white", "uv"):
        for i in range(2):
            _img(tmp_path / "frames" / f"{b}_{i:03d}.png")
        write_lp(tmp_path / f"{b}.lp", [f"frames/{b}_{i:03d}.png" for i in range(2)], _dirs(2))
    with pytest.raises(InputError, match="several light files"):
        find_input(tmp_path)
    s = find_input(tmp_path, band="uv")
    assert s.names == ["uv_000.png", "uv_001.png"] and s.matched_by == "name"
    assert [p.name for p in s.ignored] == ["white_000.png", "white_001.png"]
