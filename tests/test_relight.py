"""rtiacq.relight: model folders and exported models render to image folders."""

from __future__ import annotations

import numpy as np
import pytest

from rtiacq.core.dome import synthrti_ring_directions
from rtiacq.core.errors import InputError
from rtiacq.core.imageio import read_float
from rtiacq.core.lp import read_lp
from rtiacq.core.mlic import MLIC
from rtiacq.fit.basis import hsh_basis
from rtiacq.fit.fitting import fit_model
from rtiacq.fit.lights import FitLights
from rtiacq.fit.render import render
from rtiacq.relight import load_model, parse_light, relight_image, relight_to_folder


@pytest.fixture(scope="module")
def dome49() -> np.ndarray:
    return np.asarray(synthrti_ring_directions(), dtype=np.float64)


@pytest.fixture()
def model_dir(tmp_path, dome49):
    rng = np.random.default_rng(0)
    c = rng.uniform(-0.05, 0.05, size=(16, 20, 9, 3))
    c[..., 0, :] = 1.0
    X = np.einsum("nk,hwkc->nhwc", hsh_basis(dome49, 9), c).astype(np.float32)
    st = MLIC.from_arrays(X, dome49, encoding="srgb")
    fit_model(st, FitLights(dome49), "hsh3", out=tmp_path / "m")
    return tmp_path / "m"


def test_parse_light() -> None:
    np.testing.assert_allclose(parse_light("0.6,0"), [0.6, 0, 0.8])
    np.testing.assert_allclose(parse_light("0,0,2"), [0, 0, 1])
    for bad in ("1,1", "a,b", "0,0,0"):
        with pytest.raises(InputError):
            parse_light(bad)


def test_relight_folder_writes_images_and_lp(tmp_path, model_dir, dome49) -> None:
    m = load_model(model_dir)
    dirs = dome49[[0, 10, 48]]
    files = relight_to_folder(m, ["a.jpg", "b", "c.png"], dirs, tmp_path / "out")
    assert [f.name for f in files] == ["a.png", "b.png", "c.png"]
    lp = read_lp(tmp_path / "out" / "relit.lp")
    assert lp.names == ["a.png", "b.png", "c.png"]
    np.testing.assert_allclose(lp.directions, dirs, atol=1e-6)
    img = read_float(files[1], space="srgb")
    want = np.clip(render(m, dirs[1]), 0, 1)
    assert np.abs(img - want).max() <= 0.5 / 255 + 1e-6


def test_relight_exported_web_matches_model(tmp_path, model_dir) -> None:
    """A model folder exported to the web format renders within its quantisation step."""
    from rtiacq.export.web import write_web
    m = load_model(model_dir)
    info = write_web(tmp_path / "web", m, plane_format="png")
    web = load_model(info)
    q = np.array([0.2, -0.3, 0.93])
    diff = np.abs(relight_image(web, q) - relight_image(m, q))
    assert diff.mean() < 2 / 255


def test_missing_model_is_one_line_error(tmp_path) -> None:
    with pytest.raises(InputError) as e:
        load_model(tmp_path / "nope")
    assert "\n" not in str(e.value)
