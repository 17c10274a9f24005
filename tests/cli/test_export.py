"""`rtiacq export MODEL_DIR --format ...` end to end on model folders."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "export"))
from _export_models import make  # noqa: E402

from rtiacq.cli import main  # noqa: E402
from rtiacq.export import read_model  # noqa: E402
from rtiacq.fit.model_folder import write_model  # noqa: E402
from rtiacq.fit.render import render  # noqa: E402
from rtiacq.relight import load_model  # noqa: E402


@pytest.fixture()
def folders(tmp_path):
    out = {}
    for kind, kw in (("ptm", {}), ("lptm", {}), ("hsh", {}), ("rbf", {}), ("bilinear", {}),
                     ("hsh16", {"terms": 16}), ("lin", {"fit_space": "linear"})):
        base = "hsh" if kind in ("hsh16", "lin") else kind
        out[kind] = write_model(tmp_path / f"m_{kind}", make(base, noise=0.01, **kw))
    return out


@pytest.mark.parametrize("kind,fmt", [("ptm", "ptm"), ("lptm", "ptm"), ("hsh", "rti"),
                                      ("ptm", "web"), ("lptm", "web"), ("hsh", "web"),
                                      ("rbf", "web"), ("bilinear", "web"), ("hsh", "dzi")])
def test_export_reads_back_close(folders, tmp_path, kind, fmt, capsys):
    out = tmp_path / f"out_{kind}.{fmt}"
    assert main(["export", str(folders[kind]), "--format", fmt, "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["format"] == fmt and Path(doc["out"]).exists()
    src, back = load_model(folders[kind]), read_model(out)
    light = np.array([0.2, 0.3, 0.93])
    # an exported rbf renders adaptively as OpenLIME does; compare like with like here
    rule = "fixed" if kind == "rbf" else None
    a, b = render(src, light, rbf=rule), render(back, light, rbf=rule)
    psnr = 10 * np.log10(1 / np.mean((a - b) ** 2))
    assert psnr > 36.0, (kind, fmt, psnr)


def test_default_out_and_maps(folders):
    assert main(["export", str(folders["hsh"]), "--format", "rti", "-q"]) == 0
    assert (folders["hsh"].parent / "m_hsh.rti").is_file()
    assert main(["export", str(folders["hsh"]), "--format", "normals", "-q"]) == 0
    assert main(["export", str(folders["rbf"]), "--format", "albedo", "-q"]) == 0
    assert (folders["rbf"].parent / "m_rbf_albedo.png").is_file()


@pytest.mark.parametrize("kind,fmt,msg", [("hsh16", "rti", "at most 9 terms"),
                                          ("hsh16", "web", "at most 9 terms"),
                                          ("lin", "web", "refit with --fit-space srgb"),
                                          ("lin", "rti", "refit with --fit-space srgb"),
                                          ("rbf", "ptm", "stores only ptm"),
                                          ("ptm", "rti", "stores only hsh")])
def test_refusals_exit_2_one_line_nothing_written(folders, tmp_path, kind, fmt, msg, capsys):
    out = tmp_path / "refused"
    assert main(["export", str(folders[kind]), "--format", fmt, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and len(err.splitlines()) == 1
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_bad_model_path(tmp_path, capsys):
    assert main(["export", str(tmp_path / "nope"), "--format", "web"]) == 2
    assert "model not found" in capsys.readouterr().err


def test_web_with_normals(folders, tmp_path):
    out = tmp_path / "wn"
    assert main(["export", str(folders["hsh"]), "--format", "web", "--with-normals",
                 "--out", str(out), "-q"]) == 0
    from rtiacq.export.maps import read_normal_map
    n = read_normal_map(out / "normals.jpg")
    assert n.shape == (30, 40, 3)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-5)
