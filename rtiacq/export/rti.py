"""``.rti`` (universal RTI, HSH only): RTIViewer's format, read and written (FORMATS.md §3).

Header lines ``#HSH1.2`` / ``3`` / ``W H 3`` / ``T 2 1``, then T float32 scales, T float32 biases
(little-endian, shared by R, G, B of a term), then rows top-down, per pixel
``R t0…t(T−1), G t0…, B t0…`` bytes; ``coeff = b/255·scale + bias`` on the 0–1 scale.

Mind ``rti/relight-test-hsh.rti`` in the test data: relight-cli wrote the red plane's scale and
bias for all three channels, so its green and blue decode offset (FORMATS.md §8). This reader
decodes the file as RTIViewer does; it cannot repair what the file does not hold.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rtiacq.core.atomic import write_bytes_atomic
from rtiacq.core.errors import FormatError
from rtiacq.export import _checks
from rtiacq.export._quant import banded_min_max, dequantise_rti, quantise_rti, row_bands
from rtiacq.fit.base import Model
from rtiacq.fit.basis import HSH_CLAMP_RTIVIEWER

RTI_TYPES = {0: "reserved", 1: "PTM", 2: "SH", 3: "HSH", 4: "adaptive basis"}


def _lines(data: bytes, path: Path):
    pos = 0
    line = 0
    while True:
        end = data.find(b"\n", pos)
        if end < 0 or end - pos > 4096:
            raise FormatError("header ends early; the file is truncated or not an .rti",
                              path=path, line=line + 1)
        text = data[pos:end].decode("latin-1").strip()
        line += 1
        pos = end + 1
        yield line, text, pos


def read_rti(path: str | Path) -> Model:
    """Read an HSH ``.rti`` as an ``hsh`` :class:`Model` (coefficients (H, W, T, 3), 0–1 scale).

    Raises :class:`FormatError` naming the file on a wrong magic, a non-HSH type, a bad header or
    a truncated body.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise FormatError(f"cannot read the file ({exc.strerror})", path=p) from None
    if not data.startswith(b"#HSH1.2"):
        raise FormatError(f"wrong magic {data[:12]!r}, expected '#HSH1.2'; not a universal RTI file",
                          path=p, line=1)
    it = _lines(data, p)
    fields: list[tuple[int, str]] = []
    pos = 0
    for line, text, end in it:
        pos = end
        if text.startswith("#"):
            continue
        fields.append((line, text))
        if len(fields) == 3:
            break

    def ints(idx: int, n: int, what: str) -> list[int]:
        line, text = fields[idx]
        try:
            vals = [int(v) for v in text.split()]
        except ValueError:
            raise FormatError(f"cannot read the {what} line {text[:40]!r}", path=p, line=line) from None
        if len(vals) != n:
            raise FormatError(f"the {what} line has {len(vals)} numbers, expected {n}",
                              path=p, line=line)
        return vals

    (rtype,) = ints(0, 1, "RTI type")
    if rtype != 3:
        raise FormatError(f"RTI type {rtype} ({RTI_TYPES.get(rtype, 'unknown')}) is not supported; "
                          "rtiacq reads HSH (type 3) as RTIViewer does", path=p, line=fields[0][0])
    w, h, ncol = ints(1, 3, "size")
    if ncol != 3 or w <= 0 or h <= 0:
        raise FormatError(f"size line {w} {h} {ncol}: expected a positive size and 3 colours",
                          path=p, line=fields[1][0])
    terms, _btype, esize = ints(2, 3, "basis")
    terms = {1: 4, 2: 9}.get(terms, terms)  # RTIViewer: an order instead of a count
    if terms not in (4, 9, 16) or esize != 1:
        raise FormatError(f"{terms} terms of {esize}-byte elements: rtiacq reads 4, 9 or 16 byte terms",
                          path=p, line=fields[2][0])
    need = 8 * terms + w * h * 3 * terms
    if len(data) - pos < need:
        raise FormatError(f"the file ends inside the data ({len(data) - pos} of {need} bytes "
                          "after the header); it is truncated", path=p)
    scale = np.frombuffer(data, "<f4", terms, pos).astype(np.float64)
    bias = np.frombuffer(data, "<f4", terms, pos + 4 * terms).astype(np.float64)
    if not (np.all(np.isfinite(scale)) and np.all(np.isfinite(bias))):
        raise FormatError("scale or bias is NaN/inf; the file is damaged", path=p)
    px = np.frombuffer(data, np.uint8, w * h * 3 * terms, pos + 8 * terms).reshape(h, w, 3, terms)
    coeffs = dequantise_rti(px, scale, bias).transpose(0, 1, 3, 2)  # (H, W, T, 3)
    return Model(model="hsh", params={"terms": terms, "colorspace": "rgb",
                                      "theta_clamp_rad": HSH_CLAMP_RTIVIEWER},
                 coeffs=np.ascontiguousarray(coeffs), lights=np.zeros((0, 3)), fit_space="srgb",
                 size_px=(w, h), info={"source": str(p), "format": "rti",
                                       "scale": scale.tolist(), "bias": bias.tolist()})


def encode_rti(model: Model) -> bytes:
    """Quantise an hsh model (4 or 9 terms) into ``.rti`` bytes, one scale/bias per term over
    R, G and B together (exact min/max, so every value is within half a step)."""
    _checks.require_model(model, ".rti", ("hsh",))
    _checks.require_srgb(model, ".rti")
    _checks.require_hsh_terms(model, ".rti")
    _checks.require_finite(model, ".rti")
    W, H = model.size_px
    T = model.n_terms
    bands = list(row_bands(H, W * 3 * T))

    def terms_last(r: slice) -> np.ndarray:  # (h, W, 3, T)
        return np.asarray(model.coeffs[r], np.float64).transpose(0, 1, 3, 2)

    lo, hi = banded_min_max(terms_last, bands, T)
    # the header stores float32: quantise with the values the reader will see
    lo32 = lo.astype("<f4")
    sc32 = (hi - lo).astype("<f4")
    lo64, sc64 = lo32.astype(np.float64), sc32.astype(np.float64)
    b = np.empty((H, W, 3, T), dtype=np.uint8)
    for r in bands:
        b[r] = quantise_rti(terms_last(r), lo64, lo64 + sc64)[0]
    head = f"#HSH1.2\n3\n{W} {H} 3\n{T} 2 1\n".encode("ascii")
    return head + sc32.tobytes() + lo32.tobytes() + np.ascontiguousarray(b).tobytes()


def write_rti(path: str | Path, model: Model) -> Path:
    """Write an hsh model as a ``.rti`` atomically; returns the path. 16-term HSH is refused."""
    data = encode_rti(model)
    out = Path(path)
    write_bytes_atomic(out, data)
    return out
