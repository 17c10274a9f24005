import json

import numpy as np

from rtiacq.bench.decode import decode_seconds, main
from rtiacq.core.imageio import write_image


def test_decode_bench_runs(tmp_path, capsys):
    for i in range(3):
        write_image(tmp_path / f"f{i}.png", np.zeros((20, 30, 3), np.uint8))
    assert decode_seconds(sorted(tmp_path.glob("*.png"))) > 0
    assert main([str(tmp_path), "--repeat", "1", "--json"]) == 0
    row = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert row["frames"] == 3 and row["size"] == "30x20"
    assert row["s_per_mp"] > 0
    assert main([str(tmp_path / "missing")]) == 2
