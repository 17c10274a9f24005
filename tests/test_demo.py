"""``rtiacq demo`` runs the whole chain on a fresh scene and its errors are small."""

from __future__ import annotations

import re

from rtiacq.cli import main
from rtiacq.demo import run_demo


def _number(text: str, label: str) -> float:
    m = re.search(label + r" ([0-9.]+)", text)
    assert m, f"{label!r} not in {text!r}"
    return float(m.group(1))


def test_quick_demo_every_step_runs_with_small_errors(tmp_path):
    rows = {r.step: r for r in run_demo(tmp_path / "demo", size_px=256, quick=True)}
    assert not [r for r in rows.values() if r.result.startswith("skipped: not built")]
    cal = rows["calibrate"]
    assert "2 spheres found" in cal.result
    assert _number(cal.error, "light error mean") <= 1.0
    assert _number(cal.error, "max") <= 3.0
    assert _number(rows["fit normals"].error, "normal error mean") <= 8.0
    # The multi-material scene has metals and gold: measured 20.96 dB (HSH3) and 19.08 dB
    # (PTM) over the whole frame, at 20 held-out lights from 11 to 78 degrees elevation.
    hsh3 = _number(rows["fit hsh3"].error, "held-out PSNR")
    assert hsh3 >= 19.5
    assert hsh3 > _number(rows["fit ptm"].error, "held-out PSNR")
    assert (tmp_path / "demo" / "export" / "hsh3-web" / "web" / "info.json").exists()


def test_demo_refuses_a_scene_too_small(tmp_path, capsys):
    assert main(["demo", "--size", "128", "--out", str(tmp_path / "d")]) == 2
    assert "--size 128 is too small" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()
