import json

import numpy as np

from rtiacq.bench.decode import decode_seconds, main
from rtiacq.core.imagewrite import write_image


def test_decode_bench_runs(tmp_path, capsys):
    for i in range(3):
        write_image(tmp_path / f"f{i}.png", np.zeros((20, 30, 3), np.uint8))
    assert decode_seconds(sorted(tmp_path.glob("*.png"))) > 0
    assert decode_seconds(sorted(tmp_path.glob("*.png")), luma=True) > 0
    assert main([str(tmp_path), "--repeat", "1", "--json"]) == 0
    rows = [json.loads(r) for r in capsys.readouterr().out.strip().splitlines()]
    row = rows[0]
    assert row["frames"] == 3 and row["size"] == "30x20" and row["ratio"] == 1.0
    assert row["s_per_mp"] > 0
    assert [r["what"] for r in rows[1:]] == ["mlic in memory + bands",
                                             "mlic on-disk cache + bands"]
    assert all(r["ratio"] > 0 and r["frames"] == 3 for r in rows[1:])
    assert main([str(tmp_path / "missing")]) == 2
