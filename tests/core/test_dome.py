import json
import warnings

import numpy as np
import pytest

from rtiacq.core.dome import (
    DomeGeometry,
    Led,
    builtin_dome,
    builtin_domes,
    even_directions,
    read_dome,
    synthrti_ring_directions,
    write_dome_json,
)
from rtiacq.core.errors import FormatError, InputError, RtiacqWarning
from rtiacq.core.geometry import angle_between_deg
from rtiacq.core.lp import read_lp


def _quiet(fn, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RtiacqWarning)
        return fn(*a, **kw)


def test_synthrti_ring_matches_the_real_file(shared_data):
    lp = _quiet(read_lp, shared_data / "synthrti/Single/Object1/material1/Dome/dirs.lp")
    ours = synthrti_ring_directions()
    assert ours.shape == (49, 3)
    # the file has 4 decimals: 1e-4 per component is ~0.01 deg
    assert np.max(angle_between_deg(ours, lp.directions)) < 0.01


def test_even_directions():
    d = even_directions(76, min_elevation_deg=10)
    assert d.shape == (76, 3) and np.allclose(np.linalg.norm(d, axis=1), 1)
    assert d[:, 2].min() >= np.sin(np.radians(10)) - 1e-12
    # evenly spread: nearest-neighbour angles vary by less than a factor 2
    ang = angle_between_deg(d[:, None], d[None])
    np.fill_diagonal(ang, 360)
    nn = ang.min(axis=1)
    assert nn.max() / nn.min() < 2.0


def test_dome_json_round_trip(tmp_path):
    leds = tuple(Led(i, "white" if i < 3 else "uv", (10.0 * i + 1, -2.0, 300.0))
                 for i in range(5))
    dome = DomeGeometry("test", True, 300.0, leds)
    p = tmp_path / "dome.json"
    write_dome_json(p, dome)
    back = read_dome(p)
    assert back == dome
    assert json.loads(p.read_text())["format_version"] == "1.0"
    assert back.bands() == ["white", "uv"] and len(back.band("uv").leds) == 2
    assert np.allclose(np.linalg.norm(back.directions(), axis=1), 1)
    with pytest.raises(InputError):
        back.band("ir")


def test_dome_json_errors(tmp_path):
    p = tmp_path / "dome.json"
    p.write_text(json.dumps({"format_version": "1.0", "model": "x", "leds": [
        {"index": 0, "band": "w", "position_mm": [0, 0, 1]},
        {"index": 0, "band": "w", "position_mm": [0, 1, 1]}]}))
    with pytest.raises(FormatError, match="duplicate LED index 0"):
        read_dome(p)
    p.write_text(json.dumps({"leds": [{"index": 0, "position_mm": [0, 1]}]}))
    with pytest.raises(FormatError, match="position_mm"):
        read_dome(p)
    with pytest.raises(InputError):
        read_dome(tmp_path / "none.json")


def test_real_lp_domes(shared_data):
    ra = _quiet(read_dome, shared_data / "domes/rtiacquire/rtiacquire.lp", radius_mm=250)
    assert len(ra.leds) == 76 and ra.radius_mm == 250
    assert np.allclose(ra.directions()[0], [-0.015760, 0.196076, 0.980462], atol=1e-6)
    assert np.allclose(np.linalg.norm(ra.positions_mm(), axis=1), 250)
    d1 = _quiet(read_dome, shared_data / "domes/cceh-rti/dome1.lp")
    assert len(d1.leds) == 60 and d1.radius_mm is None


def test_bare_xyz_positions(tmp_path):
    p = tmp_path / "leds.txt"
    p.write_text("0 0 300\n300 0 10\n0 -290 50\n")
    d = _quiet(read_dome, p)
    assert np.allclose(d.positions_mm()[1], [300, 0, 10])
    assert d.radius_mm == pytest.approx(np.median([300, np.hypot(300, 10), np.hypot(290, 50)]))
    p.write_text("hello world\n")
    with pytest.raises(FormatError, match="not a dome file"):
        read_dome(p)


def test_relight_dome(tmp_path):
    dirs = even_directions(6)
    doc = {"label": "mydome", "domeDiameter": 400, "lightConfiguration": "directional",
           "directions": [{"x": x, "y": y, "z": z} for x, y, z in dirs],
           "positionsSphere": [], "positions3d": [], "imageWidth": 0, "verticalOffset": 0}
    p = tmp_path / "a.dome"
    p.write_text(json.dumps(doc, indent=4))
    g = read_dome(p)
    assert g.model == "mydome" and g.radius_mm == 200
    assert np.allclose(g.directions(), dirs)
    doc["lightConfiguration"] = "lights3d"
    doc["positions3d"] = [{"x": 10 * x, "y": 10 * y, "z": 10 * z + 1} for x, y, z in dirs]
    p.write_text(json.dumps(doc))
    g3 = read_dome(p)
    assert np.allclose(g3.positions_mm()[0], 10 * dirs[0] + [0, 0, 1])


def test_builtin_domes_load():
    for name in builtin_domes():
        g = builtin_dome(name)
        assert g.leds and np.all(np.isfinite(g.directions()))
    with pytest.raises(InputError, match="no built-in dome"):
        builtin_dome("no-such-dome")
