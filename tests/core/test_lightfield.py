import numpy as np
import pytest

from rtiacq.core.errors import FormatError, VersionError
from rtiacq.core.lightfield import LightField, read_lightfield, write_lightfield


def _field(size=(64, 48), g=5, n=3):
    """A field that is linear in (u, v), so bilinear interpolation must reproduce it exactly."""
    gu, gv = LightField.grid_nodes(size, g)
    uu, vv = np.meshgrid(gu, gv)
    dirs = np.stack([np.stack([0.002 * uu * (i + 1) - 0.05, 0.1 - 0.003 * vv,
                               np.ones_like(uu)], -1) for i in range(n)]).astype(np.float32)
    inten = np.stack([1 + 0.01 * uu - 0.004 * vv + i for i in range(n)]).astype(np.float32)
    return LightField([f"f{i}" for i in range(n)], gu, gv, dirs, inten), (uu, vv)


def test_sample_is_bilinear_and_unit():
    lf, _ = _field()
    u = np.array([0.0, 10.3, 63.0, 31.7])
    v = np.array([0.0, 5.2, 47.0, 20.0])
    d, k = lf.sample(1, u, v)
    ref = np.stack([0.004 * u - 0.05, 0.1 - 0.003 * v, np.ones_like(u)], -1)
    ref /= np.linalg.norm(ref, axis=1, keepdims=True)
    assert np.max(np.abs(d - ref)) < 1e-5
    assert np.allclose(np.linalg.norm(d, axis=1), 1, atol=1e-12)
    assert np.max(np.abs(k - (2 + 0.01 * u - 0.004 * v))) < 1e-5
    # outside the grid: clamped to the edge
    d2, k2 = lf.sample(0, -5.0, 100.0)
    d3, k3 = lf.sample(0, 0.0, 47.0)
    assert np.allclose(d2, d3) and np.allclose(k2, k3)


def test_rows_match_sample():
    lf, _ = _field()
    d, k = lf.rows(2, 10, 14, 64)
    assert d.shape == (4, 64, 3) and k.shape == (4, 64) and d.dtype == np.float32
    uu, vv = np.meshgrid(np.arange(64.0), np.arange(10.0, 14.0))
    ds, ks = lf.sample(2, uu, vv)
    assert np.max(np.abs(d - ds)) < 1e-6 and np.max(np.abs(k - ks)) < 1e-5


def test_constant_and_round_trip(tmp_path):
    dirs = np.array([[0, 0, 2.0], [0.6, 0, 0.8]])
    lf = LightField.constant(["a.jpg", "b.jpg"], dirs, (100, 80), grid=17)
    assert lf.directions.shape == (2, 17, 17, 3) and lf.is_constant()
    assert lf.grid_u[0] == 0 and lf.grid_u[-1] == 99 and lf.grid_v[-1] == 79
    d, k = lf.sample(0, 37.2, 12.9)
    assert np.allclose(d, [0, 0, 1]) and k == pytest.approx(1)
    p = tmp_path / "lightfield.npz"
    write_lightfield(p, lf)
    back = read_lightfield(p)
    assert back.frames == ["a.jpg", "b.jpg"]
    assert np.array_equal(back.directions, lf.directions)
    assert np.array_equal(back.intensity, lf.intensity)
    assert np.array_equal(back.grid_u, lf.grid_u)


def test_bad_files(tmp_path):
    p = tmp_path / "bad.npz"
    np.savez(p, frames=np.array(["a"]), grid_u=np.zeros(2))
    with pytest.raises(FormatError, match="lacks"):
        read_lightfield(p)
    lf = LightField.constant(["a"], np.array([[0, 0, 1.0]]), (10, 10), grid=3)
    np.savez(p, format_version=np.array("2.0"), frames=np.array(lf.frames), grid_u=lf.grid_u,
             grid_v=lf.grid_v, directions=lf.directions, intensity=lf.intensity)
    with pytest.raises(VersionError):
        read_lightfield(p)
    np.savez(p, frames=np.array(["a", "b"]), grid_u=lf.grid_u, grid_v=lf.grid_v,
             directions=lf.directions, intensity=lf.intensity)
    with pytest.raises(FormatError, match="disagree"):
        read_lightfield(p)


def test_rows_of_a_column_range_are_the_slice_of_the_whole_rows():
    rng = np.random.default_rng(3)
    d = rng.normal(size=(2, 5, 5, 3))
    d[..., 2] = np.abs(d[..., 2]) + 1.0
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    gu, gv = LightField.grid_nodes((64, 48), 5)
    lf = LightField(["a", "b"], gu, gv, d.astype(np.float32),
                    rng.uniform(0.5, 1.5, (2, 5, 5)).astype(np.float32))
    full_d, full_k = lf.rows(1, 10, 30, 64)
    part_d, part_k = lf.rows(1, 10, 30, 20, u0=37)
    np.testing.assert_allclose(part_d, full_d[:, 37:57], atol=1e-6)
    np.testing.assert_allclose(part_k, full_k[:, 37:57], atol=1e-6)
