"""Held-out accuracy on SynthRTI (fit on Dome, 8-bit sRGB PSNR on Test)."""

from __future__ import annotations

import numpy as np
import pytest

from rtiacq.evaluate import psnr_db
from rtiacq.fit.fitting import fit_model
from rtiacq.fit.render import render, to_srgb_display

MULTI = ["Multi/Object1/material1", "Multi/Object2/material3", "Multi/Object3/material1"]


def _held_out_psnr(shared_data, item, models, rbf=None):
    from rtiacq.pipeline import open_stack
    root = shared_data / "synthrti" / item
    if not root.is_dir():
        pytest.skip(f"{root} not present")
    dome, dl = open_stack(root / "Dome")
    test, tl = open_stack(root / "Test")
    out = {}
    with dome, test:
        photos = [test.frame(i, space="srgb") for i in range(test.n_frames)]
        for name in models:
            m = fit_model(dome, dl, name)
            ps = []
            for d, photo in zip(tl.directions, photos, strict=True):
                img = np.round(to_srgb_display(m, render(m, d, rbf=rbf)) * 255) / 255
                ps.append(psnr_db(img, photo))
            out[name] = float(np.mean(ps))
    return out


@pytest.mark.parametrize("item", [MULTI[0]] + [pytest.param(i, marks=pytest.mark.slow)
                                                for i in MULTI[1:]])
def test_hsh3_beats_ptm_on_every_multi_material_item(shared_data, item) -> None:
    r = _held_out_psnr(shared_data, item, ["ptm", "hsh3"])
    assert r["hsh3"] > r["ptm"] + 0.5, r


@pytest.mark.slow
def test_rbf_beats_hsh3_on_the_multi_material_mean(shared_data) -> None:
    fixed, adaptive, hsh = [], [], []
    for item in MULTI:
        r = _held_out_psnr(shared_data, item, ["hsh3", "rbf"])
        fixed.append(r["rbf"])
        hsh.append(r["hsh3"])
        adaptive.append(_held_out_psnr(shared_data, item, ["rbf"], rbf="adaptive")["rbf"])
    assert np.mean(fixed) > np.mean(hsh)
    assert np.mean(adaptive) > np.mean(hsh)
