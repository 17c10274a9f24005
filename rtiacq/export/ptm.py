"""``.ptm`` (PTM_1.2): RTIViewer's polynomial texture maps, read and written (FORMATS.md §2).

Written: ``PTM_FORMAT_RGB`` and ``PTM_FORMAT_LRGB`` (uncompressed, byte-exact round trip of the
quantised coefficients) and optionally ``PTM_FORMAT_JPEG_LRGB``. Read: those and
``PTM_FORMAT_JPEG_RGB``. Rows are stored bottom-up; the model keeps them top-down.
"""

from __future__ import annotations

import io
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rtiacq.core.atomic import atomic_path
from rtiacq.core.errors import ExportError, FormatError, RtiacqWarning
from rtiacq.export import _checks
from rtiacq.export._planes import decode_plane, encode_plane
from rtiacq.export._quant import (
    banded_min_max,
    dequantise_ptm,
    ptm_scale_bias,
    quantise_ptm,
    row_bands,
)
from rtiacq.fit.base import Model
from rtiacq.fit.basis import PTM_TO_RELIGHT_INDEX, RELIGHT_TO_PTM_INDEX

FORMATS = ("PTM_FORMAT_RGB", "PTM_FORMAT_LRGB", "PTM_FORMAT_JPEG_RGB", "PTM_FORMAT_JPEG_LRGB")


@dataclass(frozen=True)
class PtmFile:
    """The content of a ``.ptm`` as stored, rows top-down.

    ``coeff_bytes``: uint8 (H, W, C, 6) in file order a0…a5 (C = 3 for RGB, 1 for LRGB);
    ``rgb_bytes``: uint8 (H, W, 3) for LRGB, else None; ``scale`` (6,) float64; ``bias`` (6,) int.
    """

    version: str
    format: str
    width: int
    height: int
    scale: np.ndarray
    bias: np.ndarray
    coeff_bytes: np.ndarray
    rgb_bytes: np.ndarray | None


class _Reader:
    def __init__(self, data: bytes, path: Path) -> None:
        self.data = data
        self.pos = 0
        self.path = path
        self.line = 0

    def readline(self, what: str) -> str:
        end = self.data.find(b"\n", self.pos)
        if end < 0:
            raise FormatError(f"header ends before the {what} line; the file is truncated or not a PTM",
                              path=self.path, line=self.line + 1)
        raw = self.data[self.pos:end]
        self.pos = end + 1
        self.line += 1
        try:
            return raw.decode("ascii").strip()
        except UnicodeDecodeError:
            raise FormatError(f"the {what} line is not text; not a PTM file",
                              path=self.path, line=self.line) from None

    def numbers(self, what: str, n: int, kind: type) -> list:
        text = self.readline(what)
        parts = text.split()
        try:
            vals = [kind(float(p)) if kind is int and "." in p else kind(p) for p in parts]
        except ValueError:
            raise FormatError(f"cannot read the {what} line {text[:40]!r} as {n} numbers",
                              path=self.path, line=self.line) from None
        if len(vals) != n:
            raise FormatError(f"the {what} line has {len(vals)} values, expected {n}",
                              path=self.path, line=self.line)
        return vals

    def take(self, n: int, what: str) -> bytes:
        if self.pos + n > len(self.data):
            raise FormatError(f"the file ends inside the {what} ({len(self.data) - self.pos} of {n} "
                              "bytes present); it is truncated", path=self.path)
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out


def read_ptm_file(path: str | Path) -> PtmFile:
    """Parse a ``.ptm`` into its stored bytes (see :class:`PtmFile`).

    Raises :class:`FormatError` naming the file on a wrong magic, an unsupported format, a
    malformed header or a truncated body.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise FormatError(f"cannot read the file ({exc.strerror})", path=p) from None
    r = _Reader(data, p)
    version = r.readline("version")
    if not version.startswith("PTM_1."):
        raise FormatError(f"wrong magic {version[:20]!r}, expected PTM_1.2; not a PTM file",
                          path=p, line=1)
    fmt = r.readline("format")
    if fmt not in FORMATS:
        raise FormatError(f"unsupported PTM format {fmt[:40]!r}; rtiacq reads {', '.join(FORMATS)}",
                          path=p, line=2)
    (w,) = r.numbers("width", 1, int)
    (h,) = r.numbers("height", 1, int)
    if w <= 0 or h <= 0 or w * h > 1 << 31:
        raise FormatError(f"implausible size {w}x{h}", path=p, line=3)
    scale = np.array(r.numbers("scale", 6, float), dtype=np.float64)
    bias = np.array(r.numbers("bias", 6, int), dtype=np.int64)
    if fmt == "PTM_FORMAT_RGB":
        body = np.frombuffer(r.take(18 * w * h, "coefficient data"), np.uint8)
        coeff = body.reshape(3, h, w, 6)[:, ::-1].transpose(1, 2, 0, 3)
        return PtmFile(version, fmt, w, h, scale, bias, np.ascontiguousarray(coeff), None)
    if fmt == "PTM_FORMAT_LRGB":
        if version == "PTM_1.2":
            lum = np.frombuffer(r.take(6 * w * h, "coefficient block"), np.uint8).reshape(h, w, 6)
            rgb = np.frombuffer(r.take(3 * w * h, "colour block"), np.uint8).reshape(h, w, 3)
        else:
            both = np.frombuffer(r.take(9 * w * h, "coefficient data"), np.uint8).reshape(h, w, 9)
            lum, rgb = both[..., :6], both[..., 6:]
        return PtmFile(version, fmt, w, h, scale, bias,
                       np.ascontiguousarray(lum[::-1, :, None, :]),
                       np.ascontiguousarray(rgb[::-1]))
    return _read_jpeg_body(r, version, fmt, w, h, scale, bias)


def _read_jpeg_body(r: _Reader, version: str, fmt: str, w: int, h: int,
                    scale: np.ndarray, bias: np.ndarray) -> PtmFile:
    S = 9 if fmt == "PTM_FORMAT_JPEG_LRGB" else 18
    r.numbers("compression parameter", 1, int)
    transform = r.numbers("transforms", S, int)
    mx = r.numbers("motion vector x", S, int)
    my = r.numbers("motion vector y", S, int)
    order = r.numbers("order", S, int)
    ref = r.numbers("reference planes", S, int)
    sizes = r.numbers("compressed sizes", S, int)
    side = r.numbers("side-information sizes", S, int)
    if sorted(order) != list(range(S)):
        raise FormatError(f"the order line is not a permutation of 0…{S - 1}", path=r.path, line=11)
    if any(t == 2 and (a or b) for t, a, b in zip(transform, mx, my, strict=True)):
        raise FormatError("motion-compensated JPEG planes are not supported (nor by RTIViewer "
                          "or Relight)", path=r.path, line=8)
    stored, sides = [], []
    for k in range(S):
        jpg = r.take(sizes[k], f"JPEG stream {k}")
        plane = decode_plane(jpg, source=r.path, grey=True)
        if plane.shape != (h, w):
            raise FormatError(f"JPEG stream {k} is {plane.shape[1]}x{plane.shape[0]}, "
                              f"expected {w}x{h}", path=r.path)
        stored.append(plane.astype(np.int64))
        sides.append(r.take(side[k], f"side information {k}"))
    planes: list[np.ndarray | None] = [None] * S
    for step in range(S):
        k = order.index(step)
        v = stored[k]
        if ref[k] >= 0:
            base = planes[ref[k]]
            if base is None:
                raise FormatError(f"stream {k} is predicted from stream {ref[k]}, which is decoded "
                                  "later; the order line is inconsistent", path=r.path, line=12)
            if transform[k] == 1:
                base = 255 - base
            v = np.mod(v + base - 128, 256)
        flat = v.reshape(-1).copy()
        rec = np.frombuffer(sides[k][: len(sides[k]) // 5 * 5], np.uint8).reshape(-1, 5)
        if len(rec):
            idx = (rec[:, 0].astype(np.int64) << 24 | rec[:, 1].astype(np.int64) << 16
                   | rec[:, 2].astype(np.int64) << 8 | rec[:, 3])
            if np.any(idx >= flat.size):
                raise FormatError(f"side information of stream {k} points outside the plane",
                                  path=r.path)
            flat[idx] = rec[:, 4]
        planes[k] = flat.reshape(h, w)
    stack = np.stack(planes, axis=-1)[::-1].astype(np.uint8)  # bottom-up → top-down
    if S == 9:
        return PtmFile(version, fmt, w, h, scale, bias,
                       np.ascontiguousarray(stack[..., None, :6]), np.ascontiguousarray(stack[..., 6:]))
    coeff = stack.reshape(h, w, 3, 6)
    return PtmFile(version, fmt, w, h, scale, bias, np.ascontiguousarray(coeff), None)


def ptm_to_model(f: PtmFile, *, source: str = "") -> Model:
    """The :class:`Model` a ``.ptm`` encodes (0–1 scale, Relight term order)."""
    a = dequantise_ptm(f.coeff_bytes, f.scale, f.bias) / 255.0  # (H, W, C, 6) file order
    coeffs = np.ascontiguousarray(a[..., list(RELIGHT_TO_PTM_INDEX)].transpose(0, 1, 3, 2))
    lrgb = f.rgb_bytes is not None
    return Model(model="lptm" if lrgb else "ptm",
                 params={"terms": 6, "colorspace": "lrgb" if lrgb else "rgb"},
                 coeffs=coeffs.astype(np.float32), lights=np.zeros((0, 3)), fit_space="srgb",
                 size_px=(f.width, f.height),
                 chroma=None if not lrgb else (f.rgb_bytes.astype(np.float32) / 255.0),
                 info={"source": source, "format": f.format, "version": f.version})


def read_ptm(path: str | Path) -> Model:
    """Read a ``.ptm`` as a :class:`Model` (``ptm`` for RGB formats, ``lptm`` for LRGB)."""
    f = read_ptm_file(path)
    return ptm_to_model(f, source=str(path))


def model_to_ptm(model: Model, *, lrgb_jpeg: bool = False) -> PtmFile:
    """Quantise a ptm/lptm model into ``.ptm`` bytes (exact min/max per coefficient)."""
    _checks.require_model(model, ".ptm", ("ptm", "lptm"))
    _checks.require_srgb(model, ".ptm")
    _checks.require_finite(model, ".ptm")
    if model.n_terms != 6:
        raise ExportError(f"a .ptm holds 6 PTM terms, the model has {model.n_terms}; refit "
                          "with --model ptm")
    W, H = model.size_px
    order = list(PTM_TO_RELIGHT_INDEX)

    def file_order(r: slice) -> np.ndarray:  # (h, W, C, 6) on the 0–255 scale
        return np.asarray(model.coeffs[r], np.float64)[:, :, order, :].transpose(0, 1, 3, 2) * 255.0

    bands = list(row_bands(H, W * 6 * model.coeffs.shape[3]))
    scale, bias = ptm_scale_bias(*banded_min_max(file_order, bands, 6))
    b = np.empty((H, W, model.coeffs.shape[3], 6), dtype=np.uint8)
    for r in bands:
        b[r] = quantise_ptm(file_order(r), scale, bias)
    if model.model == "lptm":
        rgb = np.clip(np.rint(model.chroma.astype(np.float64) * 255.0), 0, 255).astype(np.uint8)
        fmt = "PTM_FORMAT_JPEG_LRGB" if lrgb_jpeg else "PTM_FORMAT_LRGB"
        return PtmFile("PTM_1.2", fmt, W, H, scale, bias, b, rgb)
    return PtmFile("PTM_1.2", "PTM_FORMAT_RGB", W, H, scale, bias, b, None)


def encode_ptm_file(f: PtmFile, *, quality: int = 95) -> bytes:
    """Serialise a :class:`PtmFile` (LF header, rows bottom-up)."""
    w, h = f.width, f.height
    coeff, rgb = f.coeff_bytes, f.rgb_bytes
    if f.format == "PTM_FORMAT_JPEG_LRGB" and w % 8:
        w8 = w - w % 8
        warnings.warn(f"PTM_FORMAT_JPEG_LRGB: width {w} cropped to {w8} (a multiple of 8, as "
                      "Relight writes it for RTIViewer)", RtiacqWarning, stacklevel=3)
        w, coeff, rgb = w8, coeff[:, :w8], rgb[:, :w8]
    head = io.StringIO()
    head.write(f"{f.version}\n{f.format}\n{w}\n{h}\n")
    head.write(" ".join(f"{s:.9g}" for s in f.scale) + "\n")
    head.write(" ".join(str(int(b)) for b in f.bias) + "\n")
    if f.format == "PTM_FORMAT_RGB":
        body = coeff[::-1].transpose(2, 0, 1, 3).tobytes()  # (C, H, W, 6) bottom-up
        return head.getvalue().encode("ascii") + body
    if f.format == "PTM_FORMAT_LRGB":
        body = coeff[::-1, :, 0, :].tobytes() + rgb[::-1].tobytes()
        return head.getvalue().encode("ascii") + body
    if f.format == "PTM_FORMAT_JPEG_LRGB":
        planes = np.concatenate([coeff[:, :, 0, :], rgb], axis=-1)[::-1]
        streams = [encode_plane(np.ascontiguousarray(planes[..., k]), "jpg", quality=quality)
                   for k in range(9)]
        zeros = " ".join(["0"] * 9)
        head.write(f"{quality}\n{zeros}\n{zeros}\n{zeros}\n")
        head.write(" ".join(str(k) for k in range(9)) + "\n")
        head.write(" ".join(["-1"] * 9) + "\n")
        head.write(" ".join(str(len(s)) for s in streams) + "\n")
        head.write(zeros + "\n")
        return head.getvalue().encode("ascii") + b"".join(streams)
    raise ValueError(f"rtiacq does not write {f.format}")


def write_ptm(path: str | Path, model: Model, *, jpeg: bool = False, quality: int = 95) -> Path:
    """Write a ptm (``PTM_FORMAT_RGB``) or lptm (``PTM_FORMAT_LRGB``, or ``PTM_FORMAT_JPEG_LRGB``
    with ``jpeg=True``) model as a ``.ptm``, atomically. Returns the path written."""
    f = model_to_ptm(model, lrgb_jpeg=jpeg)
    data = encode_ptm_file(f, quality=quality)
    out = Path(path)
    with atomic_path(out) as tmp:
        tmp.write_bytes(data)
    return out
