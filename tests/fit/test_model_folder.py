"""The model folder: round trip, versions, unknown models, nothing half-written."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rtiacq.core.errors import FitError, FormatError, InputError, VersionError
from rtiacq.core.mlic import MLIC
from rtiacq.fit.basis import hsh_basis
from rtiacq.fit.fitting import FitOptions, fit_model
from rtiacq.fit.lights import FitLights
from rtiacq.fit.model_folder import read_model_folder, write_model
from rtiacq.fit.render import render


def _stack(dome49, seed=0, h=6, w=5):
    rng = np.random.default_rng(seed)
    c = rng.uniform(-0.05, 0.05, size=(h, w, 9, 3))
    c[..., 0, :] = 1.0
    X = np.einsum("nk,hwkc->nhwc", hsh_basis(dome49, 9), c).astype(np.float32)
    return MLIC.from_arrays(X, None, encoding="srgb")


@pytest.mark.parametrize("name", ["ptm", "lptm", "hsh3", "rbf", "bilinear", "normals"])
def test_round_trip_every_model(tmp_path, dome49, name) -> None:
    st = _stack(dome49)
    out = tmp_path / name
    m = fit_model(st, FitLights(dome49), name, FitOptions(planes=4), out=out)
    back = read_model_folder(out)
    assert back.model == m.model and back.params == m.params
    assert back.size_px == (5, 6) and back.fit_space == m.fit_space
    np.testing.assert_allclose(back.lights, dome49, atol=1e-7)
    q = np.array([0.2, 0.3, 0.93])
    np.testing.assert_array_equal(render(back, q), render(m, q))
    doc = json.loads((out / "model.json").read_text())
    assert doc["format_version"] == "1.0"
    for key in ("rtiacq_version", "model", "params", "fit_space", "size_px", "lights",
                "per_pixel_lights", "residual_rms", "conditioning", "input", "seconds"):
        assert key in doc


def test_streamed_equals_in_memory(tmp_path, dome49) -> None:
    st = _stack(dome49, h=40, w=7)
    mem = fit_model(st, FitLights(dome49), "hsh3", FitOptions(budget_mb=0.01))
    disk = fit_model(st, FitLights(dome49), "hsh3", FitOptions(budget_mb=0.01),
                     out=tmp_path / "m")
    np.testing.assert_array_equal(np.load(tmp_path / "m" / "coeffs.npy"), mem.coeffs)
    assert disk.residual_rms == pytest.approx(mem.residual_rms)


def test_newer_version_is_refused(tmp_path, dome49) -> None:
    m = fit_model(_stack(dome49), FitLights(dome49), "ptm")
    write_model(tmp_path / "m", m)
    doc = json.loads((tmp_path / "m" / "model.json").read_text())
    doc["format_version"] = "2.0"
    (tmp_path / "m" / "model.json").write_text(json.dumps(doc))
    with pytest.raises(VersionError) as e:
        read_model_folder(tmp_path / "m")
    assert "\n" not in str(e.value) and "2.0" in str(e.value)
    doc["format_version"] = "1.7"   # a newer minor is read
    (tmp_path / "m" / "model.json").write_text(json.dumps(doc))
    assert read_model_folder(tmp_path / "m").model == "ptm"


def test_unknown_model_name(tmp_path, dome49) -> None:
    with pytest.raises(FitError, match="unknown model 'ptm7'"):
        fit_model(_stack(dome49), FitLights(dome49), "ptm7", out=tmp_path / "x")
    assert not (tmp_path / "x").exists()
    m = fit_model(_stack(dome49), FitLights(dome49), "ptm")
    write_model(tmp_path / "m", m)
    doc = json.loads((tmp_path / "m" / "model.json").read_text())
    doc["model"] = "wavelet"
    (tmp_path / "m" / "model.json").write_text(json.dumps(doc))
    with pytest.raises(FormatError, match="unknown model 'wavelet'"):
        read_model_folder(tmp_path / "m")


def test_nan_data_leaves_nothing(tmp_path, dome49) -> None:
    st = _stack(dome49, h=40, w=5)
    px = np.stack([st.frame(i, space="srgb") for i in range(49)])
    px[3, 30, 2, 1] = np.nan
    bad = MLIC.from_arrays(px, None, encoding="srgb")
    with pytest.raises(FitError, match="NaN or inf") as e:
        fit_model(bad, FitLights(dome49), "hsh3", FitOptions(budget_mb=0.01),
                  out=tmp_path / "m")
    assert "\n" not in str(e.value)
    assert list(tmp_path.iterdir()) == []


def test_mismatched_light_count(tmp_path, dome49) -> None:
    with pytest.raises(InputError, match="48 lights"):
        fit_model(_stack(dome49), FitLights(dome49[:48]), "hsh3", out=tmp_path / "m")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError, match="NaN or inf"):
        FitLights(np.where(np.arange(49)[:, None] == 3, np.nan, dome49))
