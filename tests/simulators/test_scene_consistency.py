"""End to end: photometric stereo on the written JPEG frames and lights.lp, with the truth's
shadow masks, recovers the truth normals and albedo (every convention agrees)."""

from __future__ import annotations

import numpy as np

from rtiacq.core.imageio import read_float
from rtiacq.core.lp import read_lp
from simulators.scene import SceneConfig, read_truth, simulate


def test_photometric_stereo_recovers_truth_normals(tmp_path):
    out = tmp_path / "ps"
    simulate(SceneConfig(size_px=(160, 160), spheres=2, sphere_diameter_px=30,
                         material="plaster", drift_px=0.0), out)
    t = read_truth(out, shadows=True)
    lp = read_lp(out / "lights.lp")
    img = np.stack([read_float(out / "frames" / n).mean(axis=2) for n in lp.names])
    n_frames, h, w = img.shape
    m = t["lit"].reshape(n_frames, -1).astype(np.float64)
    x = img.reshape(n_frames, -1).astype(np.float64)
    ldir = lp.directions
    a = np.einsum("np,ni,nj->pij", m, ldir, ldir)          # per-pixel normal equations
    b = np.einsum("np,ni,np->pi", m, ldir, x)
    ok = m.sum(axis=0) >= 8
    g = np.zeros((h * w, 3))
    g[ok] = np.linalg.solve(a[ok], b[ok][..., None])[..., 0]
    n = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12)
    nt = t["normals"].reshape(-1, 3)
    sphere = t["material_index"].reshape(-1) == max(m["index"] for m in t["materials"])
    sel = ok & ~sphere
    err = np.degrees(np.arccos(np.clip(np.sum(n * nt, axis=1), -1, 1)))[sel]
    assert err.mean() < 0.4 and np.percentile(err, 99) < 2.0, (err.mean(), np.percentile(err, 99))
    grey = t["albedo"].reshape(-1, 3).mean(axis=1)[sel]
    ratio = np.linalg.norm(g, axis=1)[sel] / grey
    assert abs(np.median(ratio) - 1) < 0.01
