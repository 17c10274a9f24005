import pytest

from rtiacq.core.atomic import atomic_dir, atomic_path, write_bytes_atomic, write_text_atomic


def test_atomic_path_success_and_failure(tmp_path):
    target = tmp_path / "a.txt"
    write_text_atomic(target, "one\n")
    assert target.read_text() == "one\n"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        assert tmp.suffix == ".txt" and tmp.parent == tmp_path
        tmp.write_text("half")
        raise RuntimeError("boom")
    assert target.read_text() == "one\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]
    write_bytes_atomic(target, b"\x00\x01")
    assert target.read_bytes() == b"\x00\x01"


def test_atomic_dir(tmp_path):
    out = tmp_path / "out"
    with atomic_dir(out) as d:
        (d / "x").write_text("1")
        assert not out.exists()
    assert (out / "x").read_text() == "1"
    with pytest.raises(ValueError), atomic_dir(out) as d:
        (d / "y").write_text("2")
        raise ValueError
    assert sorted(p.name for p in out.iterdir()) == ["x"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    with atomic_dir(out) as d:
        (d / "z").write_text("3")
    assert sorted(p.name for p in out.iterdir()) == ["z"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
