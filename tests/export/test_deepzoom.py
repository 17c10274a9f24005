"""Deep zoom tiling: Relight/OpenLIME `deepzoom` levels, the .dzi text, reassembly."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from rtiacq.core.errors import FormatError
from rtiacq.export.deepzoom import dzi_text, level_count, level_sizes, read_dzi, write_dzi


def test_levels_match_the_real_folders():
    # SimpleRTIDome coin (Relight): 4 levels 130x133 … 1042x1066; OpenLIME hsh: 3 levels
    assert level_sizes(1042, 1066) == [(130, 133), (260, 266), (521, 533), (1042, 1066)]
    assert level_count(1024, 1024) == 3 and level_count(256, 200) == 1 and level_count(100, 90) == 1
    for m in (257, 300, 511, 512, 1000, 2048, 3000):
        assert level_count(m, m) == math.ceil(math.log2(m / 256)) + 1


def test_dzi_text_is_relights_seven_lines():
    lines = dzi_text(1042, 1066).split("\n")
    assert lines[:7] == ['<?xml version="1.0" encoding="UTF-8"?>',
                         '<Image xmlns="http://schemas.microsoft.com/deepzoom/2008"',
                         '  Format="jpg"', '  Overlap="0"', '  TileSize="256">',
                         '  <Size Height="1066" Width="1042"/>', '</Image>']
    assert lines[7:] == [""]


def test_write_then_read_png_exact_and_tiles(tmp_path):
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (533, 700, 3), dtype=np.uint8)
    dzi = write_dzi(tmp_path / "plane_0", img, fmt="png")
    assert dzi.name == "plane_0.dzi"
    files = tmp_path / "plane_0_files"
    assert sorted(int(p.name) for p in files.iterdir()) == [0, 1, 2]
    # level 0 is one tile; tiles 256 px, last column/row narrower, no overlap
    assert [p.name for p in (files / "0").iterdir()] == ["0_0.png"]
    last = sorted(p.name for p in (files / "2").iterdir())
    assert len(last) == 3 * 3 and Image.open(files / "2" / "2_2.png").size == (700 - 512, 533 - 512)
    assert Image.open(files / "1" / "0_0.png").size == (256, 256)
    np.testing.assert_array_equal(read_dzi(dzi), img)


def test_jpeg_tiles_close(tmp_path):
    yy, xx = np.mgrid[0:300, 0:400]
    img = np.stack([xx % 256, yy % 256, (xx + yy) % 256], -1).astype(np.uint8)
    back = read_dzi(write_dzi(tmp_path / "p", img, quality=95))
    psnr = 10 * np.log10(255.0**2 / np.mean((back.astype(float) - img) ** 2))
    assert psnr > 38.0


def test_missing_tile_and_bad_xml(tmp_path):
    dzi = write_dzi(tmp_path / "p", np.zeros((300, 300, 3), np.uint8), fmt="png")
    (tmp_path / "p_files" / "1" / "1_1.png").unlink()
    with pytest.raises(FormatError, match="tile is missing") as ei:
        read_dzi(dzi)
    assert "1_1.png" in str(ei.value)
    bad = tmp_path / "bad.dzi"
    bad.write_text("<Image")
    with pytest.raises(FormatError, match="not a valid .dzi"):
        read_dzi(bad)
