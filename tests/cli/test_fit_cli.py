"""``rtiacq fit|relight|evaluate|build`` end to end, exit codes and one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rtiacq.cli import main
from tests.test_pipeline import make_folder


@pytest.fixture()
def folder(tmp_path):
    return make_folder(tmp_path / "in")[0]


def test_fit_relight_evaluate(tmp_path, folder, capsys) -> None:
    assert main(["fit", str(folder), "--model", "hsh3", "--out", str(tmp_path / "m")]) == 0
    out = capsys.readouterr().out
    assert "fitted hsh3" in out and "kappa" in out
    assert main(["relight", str(tmp_path / "m"), "--light", "0.3,0.2",
                 "--out", str(tmp_path / "r")]) == 0
    assert (tmp_path / "r" / "relit_001.png").is_file()
    assert (tmp_path / "r" / "relit.lp").is_file()
    capsys.readouterr()
    assert main(["evaluate", str(tmp_path / "m"), str(folder), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"space", "mask", "images", "mean_psnr_db", "mean_ssim"}
    assert len(doc["images"]) == 49 and doc["mean_psnr_db"] > 30


def test_leave_one_out_cli(folder, capsys) -> None:
    assert main(["evaluate", "--leave-one-out", str(folder), "--model", "ptm",
                 "--frames", "3", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["images"]) == 3 and np.isfinite(doc["mean_psnr_db"])


def test_build_cli(tmp_path, folder, capsys) -> None:
    assert main(["build", str(folder), "--model", "ptm", "--model", "hsh4",
                 "--export", "web", "--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert "skip export hsh4 web" in out
    assert (tmp_path / "b" / "export" / "ptm" / "web" / "info.json").is_file()


@pytest.mark.parametrize("argv, words", [
    (["fit", "{folder}", "--model", "ptm9"], "unknown model"),
    (["fit", "{tmp}/missing", "--model", "ptm"], "missing"),
    (["relight", "{tmp}/nomodel", "--light", "0,0"], "model not found"),
    (["fit", "{folder}", "--model", "ptm", "--max-memory", "lots"], "--max-memory"),
])
def test_user_errors_exit_2_with_one_line(tmp_path, folder, capsys, argv, words) -> None:
    args = [a.format(folder=folder, tmp=tmp_path) for a in argv]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rtiacq: error:") and "\n" not in err
    assert words in err


def test_newer_model_folder_is_refused(tmp_path, folder, capsys) -> None:
    assert main(["fit", str(folder), "--model", "ptm", "--out", str(tmp_path / "m"), "-q"]) == 0
    mj = tmp_path / "m" / "model.json"
    doc = json.loads(mj.read_text())
    doc["format_version"] = "2.0"
    mj.write_text(json.dumps(doc))
    assert main(["relight", str(tmp_path / "m"), "--light", "0,0",
                 "--out", str(tmp_path / "r")]) == 2
    assert "2.0" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_evaluate_with_mask_and_linear_space(tmp_path, folder, capsys) -> None:
    from rtiacq.core.imagewrite import write_image
    assert main(["fit", str(folder), "--model", "hsh3", "--out", str(tmp_path / "m"), "-q"]) == 0
    mask = np.zeros((20, 24), np.uint8)
    mask[4:16, 5:19] = 255
    write_image(tmp_path / "mask.png", np.stack([mask] * 3, -1))
    capsys.readouterr()
    assert main(["evaluate", str(tmp_path / "m"), str(folder), "--mask",
                 str(tmp_path / "mask.png"), "--space", "linear", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["space"] == "linear" and doc["mask"].endswith("mask.png")
    assert doc["mean_psnr_db"] > 30
