"""`rtiacq simulate` per CLI.md: options, --json summary, one-line errors with exit 2."""

from __future__ import annotations

import json

import pytest

from rtiacq.cli import main
from simulators.scene import read_truth


def test_simulate_json_summary_and_options(tmp_path, capsys):
    out = tmp_path / "o"
    code = main(["simulate", str(out), "--size", "96x80", "--lights", "7", "--spheres", "3",
                 "--sphere-diameter", "20", "--material", "wood", "--near", "3", "--no-noise",
                 "--vignetting", "--drift", "1.5", "--white", "strip", "--format", "png16",
                 "--sphere-kind", "chrome", "--led-mm", "4", "--led-spread", "5", "--psf", "0.5",
                 "--ambient", "0.02", "--mm-per-px", "0.2", "--relief-mm", "1", "--seed", "4",
                 "--json"])
    assert code == 0
    s = json.loads(capsys.readouterr().out)
    assert s["frames"] == 7 and s["size_px"] == [96, 80] and s["lights"] == "near"
    assert s["radius_mm"] == pytest.approx(3 * 96 * 0.2)
    assert len(s["spheres"]) == 3 and s["spheres"][0]["kind"] == "chrome"
    t = read_truth(out)
    assert t["seed"] == 4 and t["format"] == "png16" and t["mm_per_px"] == 0.2
    assert t["lights"]["led_diameter_mm"] == 4 and t["blur_sigma_px"] == 0.5
    assert t["vignetting"]["model"] == "cos4" and not t["noise"]["enabled"]
    assert t["materials"][0]["name"] == "wood" and len(t["white"]) == 1
    assert 0 < max(abs(c) for d in t["drift_px"] for c in d) <= 1.5
    assert (out / "frames" / "image07.png").is_file()


def test_simulate_plain_output_mentions_folder(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "p"), "--size", "64", "--lights", "3",
                 "--spheres", "0"]) == 0
    text = capsys.readouterr().out
    assert "wrote 3 frames of 64x64" in text and str(tmp_path / "p") in text


@pytest.mark.parametrize("argv, words", [
    (["--spheres", "5"], "--spheres 5"),
    (["--white", "dots"], "--white"),
    (["--format", "bmp"], "--format"),
    (["--size", "12x"], "--size"),
    (["--lights", "nowhere.lp"], "nowhere.lp"),
    (["--material", "cheese"], "--material"),
    (["--sphere-kind", "glass"], "--sphere-kind"),
    (["--near", "0.1"], "--near"),
    (["--near", "far"], "--near"),
    (["--near", "dome"], "geometry file"),
    (["--sphere-diameter", "500"], "--sphere-diameter"),
])
def test_bad_options_exit_2_with_one_line(tmp_path, capsys, argv, words):
    out = tmp_path / "bad"
    code = main(["simulate", str(out), "--size", "256", "--sphere-diameter", "40", *argv])
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("rtiacq: error:") and err.count("\n") == 1 and words in err
    assert not out.exists() and list(tmp_path.iterdir()) == []
