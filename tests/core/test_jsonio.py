import json

import numpy as np
import pytest

from rtiacq.core.errors import FormatError, InputError, VersionError
from rtiacq.core.jsonio import read_json, write_json


def test_write_adds_version_and_reads_back(tmp_path):
    p = tmp_path / "a.json"
    write_json(p, {"x": np.arange(3), "y": np.float32(1.5)})
    doc = json.loads(p.read_text())
    assert list(doc)[0] == "format_version" and doc["format_version"] == "1.0"
    assert read_json(p) == {"format_version": "1.0", "x": [0, 1, 2], "y": 1.5}


def test_minor_ok_major_refused(tmp_path):
    p = tmp_path / "a.json"
    p.write_text('{"format_version": "1.7"}')
    assert read_json(p)["format_version"] == "1.7"
    p.write_text('{"format_version": "2.0"}')
    with pytest.raises(VersionError) as ei:
        read_json(p)
    msg = str(ei.value)
    assert "a.json" in msg and "2.0" in msg and "1.x" in msg and "\n" not in msg


def test_bad_json(tmp_path):
    p = tmp_path / "b.json"
    p.write_text('{\n "a": 1,\n oops}')
    with pytest.raises(FormatError) as ei:
        read_json(p)
    assert ei.value.line == 3
    with pytest.raises(InputError):
        read_json(tmp_path / "missing.json")
