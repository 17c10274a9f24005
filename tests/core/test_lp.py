import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtiacq.core.errors import FormatError, RtiacqWarning
from rtiacq.core.lp import format_lp, read_lp, write_lp


def _read(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RtiacqWarning)
        return read_lp(path, **kw)


def _texts(lp, level="warning"):
    return [(m.line, m.text) for m in lp.messages if m.level == level]


def _has(lp, line, fragment, level="warning"):
    return any(ln == line and fragment in t for ln, t in _texts(lp, level))


# ------------------------------------------------------------------ real files

REAL_EXPECT = {
    # path: (entries, [(line, fragment)] predicted by FORMATS.md §1.5)
    "realrti/item12/dirs.lp": (47, [(49, "count line says 47 but there are 48"),
                                    (49, "'image47.jpg' not found")]),
    "realrti/item11/dirs.lp": (54, [(2, "norms 0.795–1.060")]),
    "realrti/item2/dirs.lp": (47, [(2, "non-unit")]),
    "realrti/item5/dirs.lp": (49, [(2, "non-unit")]),
    "realrti/item6/dirs.lp": (48, [(2, "non-unit")]),
    "realrti/item8/dirs.lp": (48, [(2, "non-unit")]),
    "realrti/item9/dirs.lp": (48, [(2, "non-unit")]),
    "realrti/item7/dirs.lp": (48, [(18, "lz < 0 (-0.001191)")]),
    "realrti/item3/dirs.lp": (72, [(1, "white space around the count")]),
    "realrti/item4/dirs.lp": (63, [(1, "white space around the count")]),
    "realrti/item1/dirs.lp": (60, []),
    "realrti/item10/dirs.lp": (48, []),
    "domes/cceh-rti/dome1.lp": (60, [(1, "directions-only")]),
    "neuralrti-icon/exampledataset/dirs.lp": (72, []),
    "neuralrti-icon/exampledataset/test_lightdirs/dirs.lp": (72, [(2, "not found next to")]),
    "domes/rtiacquire/rtiacquire.lp": (76, [(2, "TAB"), (2, "not found next to")]),
    "domes/rtiacquire/preview.lp": (76, [(2, "TAB")]),
}


def test_every_real_lp_loads_with_predicted_warnings(shared_data):
    files = sorted(shared_data.rglob("*.lp"))
    assert len(files) >= 23
    for f in files:
        rel = f.relative_to(shared_data).as_posix()
        lp = _read(f)
        norms = np.linalg.norm(lp.directions, axis=1)
        assert np.all(np.abs(norms - 1) < 2e-6), rel
        assert len(lp.names) == lp.directions.shape[0] == len(lp.lines)
        if rel.startswith("synthrti/"):
            n = 49 if "/Dome/" in rel else 20
            assert len(lp.names) == n and lp.warnings() == [], (rel, lp.messages)
            if n == 49:  # the zenith light 1.0000: RTIBuilder drops it (info level)
                assert _has(lp, 50, "RTIBuilder", level="info")
            continue
        entries, expected = REAL_EXPECT[rel]
        assert len(lp.names) == entries, rel
        for line, frag in expected:
            assert _has(lp, line, frag), (rel, line, frag, lp.messages)
        if not expected:
            assert lp.warnings() == [], (rel, lp.messages)
    # the ones predicted clean stay clean, the ones with exactly the predicted defects have no others
    item12 = _read(shared_data / "realrti/item12/dirs.lp")
    assert len(item12.warnings()) == 2 and item12.names[-1] == "image46.jpg"
    item7 = _read(shared_data / "realrti/item7/dirs.lp")
    assert item7.directions[16, 2] < 0 and len(item7.warnings()) == 1
    dome1 = _read(shared_data / "domes/cceh-rti/dome1.lp")
    assert dome1.directions_only and dome1.count is None
    assert np.allclose(dome1.directions[0], [0.129535, 0.129535, 0.983078], atol=1e-6)


def test_warning_emitted_with_file_and_line(shared_data):
    f = shared_data / "realrti/item7/dirs.lp"
    with pytest.warns(RtiacqWarning) as rec:
        read_lp(f)
    assert any(str(w.message).startswith(f"{f}:18: warning: lz < 0") for w in rec)


# ------------------------------------------------------------------ variants (§1.4)

def _write(tmp_path, data, name="x.lp"):
    p = tmp_path / name
    p.write_bytes(data.encode() if isinstance(data, str) else data)
    return p


GOOD = "2\na1.jpg 0.0 0.6 0.8\na2.jpg 0.6 0.0 0.8\n"


def test_clean_file_no_warnings(tmp_path):
    for n in ("a1.jpg", "a2.jpg"):
        (tmp_path / n).write_bytes(b"")
    lp = _read(_write(tmp_path, GOOD))
    assert lp.warnings() == [] and lp.names == ["a1.jpg", "a2.jpg"]
    assert np.allclose(lp.directions, [[0, 0.6, 0.8], [0.6, 0, 0.8]])


@pytest.mark.parametrize("data, line, frag", [
    (b"\xef\xbb\xbf" + GOOD.encode(), 1, "byte-order mark"),
    (GOOD.replace("\n", "\r\n"), 1, "CRLF"),
    ("2\na1.jpg\t0.0 0.6 0.8\na2.jpg 0.6 0.0 0.8\n", 2, "TAB"),
    ("2\na1.jpg 0.0 0.6 0.8 \na2.jpg 0.6 0.0 0.8\n", 2, "trailing white space"),
    ("2\n# c\na1.jpg 0.0 0.6 0.8\na2.jpg 0.6 0.0 0.8\n", 2, "comment"),
    ("2\na1.jpg 0.0 0.6 0.8\n\na2.jpg 0.6 0.0 0.8\n", 3, "blank line inside"),
    ("2\na1.jpg 0.0 0.6 0.8 1.0\na2.jpg 0.6 0.0 0.8\n", 2, "possible extra column"),
    ("2\nmy a1.jpg 0.0 0.6 0.8\na2.jpg 0.6 0.0 0.8\n", 2, "name with spaces"),
    ("2\na1.jpg 0.0 0.6 0.8\na2.jpg 0.6 0.0 0.8\na3.jpg 0 0 1\n", 4, "count line says 2"),
    ("3\na1.jpg 0.0 0.6 0.8\na2.jpg 0.6 0.0 0.8\n", 1, "count line says 3"),
    ("2\na1.jpg 0.0 0.6 0.9\na2.jpg 0.6 0.0 0.8\n", 2, "non-unit"),
    ("2\na1.jpg 0.0 0.6 0.8\na2.jpg 0.6 0.0 -0.8\n", 3, "lz < 0"),
    ("2\na1.jpg 0.0 0.6 0.8\nA1.jpg 0.6 0.0 0.8\n", 3, "duplicate name"),
    ("2\na2.jpg 0.0 0.6 0.8\na1.jpg 0.6 0.0 0.8\n", 3, "not in sorted order"),
    ("2\na1.jpg 0.0 0.6 0.8\nzz.jpg 0.6 0.0 0.8\n", 3, "'zz.jpg' not found"),
    ("1001\n" + "".join(f"a{i:04d}.jpg 0.0 0.6 0.8\n" for i in range(1001)), 1, "> 1000"),
])
def test_warning_variants(tmp_path, data, line, frag):
    for n in ("a1.jpg", "a2.jpg"):
        (tmp_path / n).write_bytes(b"")
    lp = _read(_write(tmp_path, data))
    assert _has(lp, line, frag), lp.messages
    assert np.allclose(np.linalg.norm(lp.directions, axis=1), 1)


def test_info_rtibuilder_numbers(tmp_path):
    lp = _read(_write(tmp_path, "1\na.jpg 0 0 1.0\n"), check_names=False)
    assert _has(lp, 2, "RTIBuilder", level="info") and lp.warnings() == []


@pytest.mark.parametrize("data, line, frag", [
    ("", 1, "empty"),
    ("x\na.jpg 0 0 1\n", 1, "not an integer"),
    ("0\n", 1, "at least 1"),
    ("-3\na.jpg 0 0 1\n", 1, "at least 1"),
    ("2\na.jpg 0 0 1\nb.jpg 0 1\n", 3, "expected 'name x y z'"),
    ("1\na.jpg,0.1,0.2,0.9\n", 2, "expected 'name x y z'"),
    ("1\na.jpg 0 zero 1\n", 2, "cannot read number 'zero'"),
    ("1\na.jpg 0 nan 1\n", 2, "cannot read number"),
    ("2\na.jpg 0 0 1\nb.jpg 0 0 0.00001\n", 3, "too close to the origin"),
    ("0.1 0.2 0.97\n0.1 0.2\n", 2, "directions-only"),
])
def test_error_variants(tmp_path, data, line, frag):
    p = _write(tmp_path, data)
    with pytest.raises(FormatError) as ei:
        _read(p)
    e = ei.value
    assert e.line == line and e.path == str(p) and frag in str(e), str(e)
    assert str(e).startswith(f"{p}:{line}: ") and "\n" not in str(e)


# ------------------------------------------------------------------ writer

def test_canonical_form(tmp_path):
    p = tmp_path / "out.lp"
    write_lp(p, ["a\\b.jpg", "c.jpg"], np.array([[0, 0, 2.0], [0.3, -0.4, 0.5]]))
    assert p.read_bytes() == (b"2\na/b.jpg 0.000000 0.000000 0.999999\n"
                              b"c.jpg 0.424264 -0.565685 0.707107\n")
    with pytest.raises(ValueError):
        format_lp(["has space.jpg"], np.array([[0, 0, 1.0]]))
    with pytest.raises(ValueError):
        format_lp(["a.jpg"], np.array([[0, 0, 0.0]]))


_names = st.lists(st.text("abcXYZ019_-.", min_size=1, max_size=12), min_size=1, max_size=30)


@settings(max_examples=150, deadline=None)
@given(_names, st.data())
def test_round_trip_byte_for_byte(tmp_path_factory, names, data):
    n = len(names)
    v = np.array(data.draw(st.lists(st.tuples(*[st.floats(-1, 1)] * 3), min_size=n, max_size=n)))
    v = v.reshape(n, 3)
    if np.any(np.linalg.norm(v, axis=1) < 1e-3):
        return
    d = tmp_path_factory.mktemp("lp")
    p1, p2 = d / "a.lp", d / "b.lp"
    write_lp(p1, names, v)
    lp = _read(p1, check_names=False)
    assert lp.names == names
    unit = v / np.linalg.norm(v, axis=1, keepdims=True)
    assert np.max(np.abs(lp.directions - unit)) <= 1.01e-6
    write_lp(p2, lp.names, lp.directions)
    assert p1.read_bytes() == p2.read_bytes()
