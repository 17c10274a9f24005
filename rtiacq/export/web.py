"""The Relight/OpenLIME web format: ``info.json`` + plane images, read and written (FORMATS.md §4).

Written with exactly the keys the current Relight writer (``RtiBuilder::saveJSON``) gives each
type, in its order: ``width, height, format, [pixelSizeInMM], type, [resolution], colorspace,
[sigma], lights, nplanes, quality, [basis], materials``. Planes are 8-bit JPEG (YCbCr for the
``rgb`` colour space, RGB without the transform otherwise, 4:4:4) or PNG (lossless, an option;
OpenLIME takes ``format`` as the image suffix), flat or deep-zoom tiled (§5).

Read: every type/colour space of the test data — ptm (rgb, lrgb), hsh (rgb), rbf and bilinear
(mrgb, mycc), older key sets (``sigma`` on every type, no ``quality``, the basis in
``materials.bin``), flat or ``.dzi`` planes.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rtiacq.core.atomic import atomic_dir
from rtiacq.core.errors import ExportError, FormatError
from rtiacq.export import _checks
from rtiacq.export._planes import PLANE_FORMATS, read_plane, write_plane
from rtiacq.export._quant import (
    banded_min_max,
    dequantise_web,
    printed,
    quantise_web,
    row_bands,
    value_range,
)
from rtiacq.export._webbasis import decode_basis, encode_basis, mycc_to_mrgb
from rtiacq.export.deepzoom import read_dzi, write_dzi
from rtiacq.fit.base import Model
from rtiacq.fit.basis import HSH_CLAMP_OPENLIME

#: the keys the current Relight writer gives each type (``materials`` sub-keys separately)
RELIGHT_KEYS = {
    "ptm": ["width", "height", "format", "type", "colorspace", "lights", "nplanes", "quality",
            "materials"],
    "hsh": ["width", "height", "format", "type", "colorspace", "lights", "nplanes", "quality",
            "materials"],
    "rbf": ["width", "height", "format", "type", "colorspace", "sigma", "lights", "nplanes",
            "quality", "basis", "materials"],
    "bilinear": ["width", "height", "format", "type", "resolution", "colorspace", "lights",
                 "nplanes", "quality", "basis", "materials"],
}
MATERIAL_KEYS = {"rgb": ["scale", "bias"], "lrgb": ["scale", "bias"],
                 "mrgb": ["range", "scale", "bias"], "mycc": ["range", "scale", "bias"],
                 "ycc": ["scale", "bias"]}


# ------------------------------------------------------------------------------------ writing


def _planes_and_doc(model: Model) -> tuple[Callable[[slice], np.ndarray], int, dict[str, Any]]:
    """A function giving the float planes (h, W, P) of a row slice (0–1 scale), P, and the
    type-specific JSON fields."""
    c = model.coeffs
    doc: dict[str, Any] = {}
    if model.model in ("ptm", "hsh"):
        if model.model == "ptm" and model.n_terms not in (3, 6):
            raise ExportError(f"a web ptm holds 3 or 6 terms, the model has {model.n_terms}")
        doc.update(type=model.model, colorspace="rgb")
        return (lambda r: np.asarray(c[r], np.float64).reshape(r.stop - r.start, c.shape[1], -1),
                c.shape[2] * 3, doc)
    if model.model == "lptm":
        doc.update(type="ptm", colorspace="lrgb")
        if c.shape[2] % 3:
            raise ExportError(f"a web lrgb ptm holds 3 or 6 luminance terms, not {c.shape[2]}")
        return (lambda r: np.concatenate([np.asarray(model.chroma[r], np.float64),
                                          np.asarray(c[r, :, :, 0], np.float64)], axis=-1),
                3 + c.shape[2], doc)
    # rbf, bilinear: pad the PCA planes to a multiple of 3 (a JPEG holds three)
    M = c.shape[2]
    pad = (-M) % 3
    basis = np.concatenate([model.basis, np.zeros((pad,) + model.basis.shape[1:])], axis=0)
    if model.model == "rbf":
        if model.lights.shape[0] != basis.shape[1]:
            raise ExportError(f"rbf basis has {basis.shape[1]} lights but the model lists "
                              f"{model.lights.shape[0]}")
        sigma = model.params.get("sigma")
        if sigma is None:
            raise ExportError("the rbf model has no fixed kernel width 'sigma' in its params; refit it")
        doc.update(type="rbf", colorspace="mrgb", sigma=float(sigma))
    else:
        R = int(model.params.get("grid", round(math.sqrt(basis.shape[1]))))
        if R * R != basis.shape[1]:
            raise ExportError(f"bilinear basis has {basis.shape[1]} nodes, not a square grid")
        doc.update(type="bilinear", resolution=R, colorspace="mrgb")
    flat, ranges = encode_basis(model.mean, basis)
    doc["basis"] = flat
    doc["_range"] = ranges

    def planes(r: slice) -> np.ndarray:
        v = np.asarray(c[r, :, :, 0], np.float64)
        return np.concatenate([v, np.zeros(v.shape[:2] + (pad,))], axis=-1)

    return planes, M + pad, doc


def _plane_range(planes: Callable[[slice], np.ndarray], H: int, W: int, P: int,
                 quantile: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-plane (lo, hi): exact min/max over all rows, or the quantiles of a row sample of at
    most ~2 million pixels (Relight also takes its quantiles from a pixel sample)."""
    if quantile >= 1.0:
        return banded_min_max(planes, row_bands(H, W * P), P)
    stride = max(1, math.ceil(H * W / 2e6))
    rows = [planes(slice(y, y + 1)) for y in range(0, H, stride)]
    return value_range(np.concatenate(rows, axis=0), quantile=quantile)


def _ordered_doc(model: Model, fields: dict[str, Any], *, fmt: str, quality: int,
                 scale: np.ndarray, bias: np.ndarray) -> dict[str, Any]:
    W, H = model.size_px
    doc: dict[str, Any] = {"width": int(W), "height": int(H), "format": fmt}
    mm = model.info.get("mm_per_px") or model.params.get("mm_per_px")
    if mm:
        doc["pixelSizeInMM"] = float(mm)
    doc["type"] = fields["type"]
    if "resolution" in fields:
        doc["resolution"] = fields["resolution"]
    doc["colorspace"] = fields["colorspace"]
    if "sigma" in fields:
        doc["sigma"] = fields["sigma"]
    lights = np.asarray(model.lights, dtype=np.float64).reshape(-1, 3)
    if len(lights):
        doc["lights"] = [round(float(v), 6) for v in lights.reshape(-1)]
    doc["nplanes"] = int(len(scale))
    doc["quality"] = int(quality)
    if "basis" in fields:
        doc["basis"] = fields["basis"]
    mat: dict[str, Any] = {}
    if "_range" in fields:  # scale, bias and range are already as printed (encode_web)
        mat["range"] = [float(r) for r in fields["_range"]]
    mat["scale"] = [float(v) for v in scale]
    mat["bias"] = [float(v) for v in bias]
    doc["materials"] = [mat]
    return doc


def _json_text(doc: dict[str, Any]) -> str:
    """One top-level key per line (as Relight writes it), values compact."""
    parts = [f'"{k}": {json.dumps(v, separators=(",", ":"))}' for k, v in doc.items()]
    return "{\n" + ",\n".join(parts) + "\n}\n"


def encode_web(model: Model, *, range_quantile: float = 0.995,
               quality: int = 95, fmt: str = "jpg") -> tuple[dict[str, Any], np.ndarray]:
    """The ``info.json`` document and the uint8 plane stack (H, W, 3·J) for ``model``."""
    _checks.require_model(model, "web", ("ptm", "lptm", "hsh", "rbf", "bilinear"))
    _checks.require_srgb(model, "web")
    _checks.require_hsh_terms(model, "web")
    _checks.require_finite(model, "web")
    if fmt not in PLANE_FORMATS:
        raise ExportError(f"plane format {fmt!r}: choose one of {', '.join(PLANE_FORMATS)}")
    planes, P, fields = _planes_and_doc(model)
    W, H = model.size_px
    lo, hi = _plane_range(planes, H, W, P, range_quantile)
    if fields["colorspace"] == "lrgb":  # base colour: raw bytes, scale 1, bias 0 (Relight)
        lo[:3], hi[:3] = 0.0, 1.0
    # quantise with the scale/bias exactly as printed in the JSON
    scale, bias = printed(hi - lo), printed(-lo / (hi - lo))
    lo_r = -bias * scale
    b = np.zeros((H, W, P + (-P) % 3), dtype=np.uint8)
    for r in row_bands(H, W * P):
        b[r, :, :P] = quantise_web(planes(r), lo_r, lo_r + scale)[0]
    doc = _ordered_doc(model, fields, fmt=fmt, quality=quality, scale=scale, bias=bias)
    return doc, b


def write_web(folder: str | Path, model: Model, *, quality: int = 95, plane_format: str = "jpg",
              tiled: bool = False, range_quantile: float = 0.995, normals: bool = False) -> Path:
    """Write ``model`` as a web folder (``info.json`` + planes), atomically as a whole.

    Parameters
    ----------
    folder : output folder (replaced as a whole on success).
    quality : JPEG quality of the planes.
    plane_format : ``"jpg"`` (Relight's) or ``"png"`` (lossless).
    tiled : deep-zoom tiles (``plane_i.dzi`` + ``plane_i_files/``) instead of flat planes.
    range_quantile : fraction of each plane's values inside its 8-bit range (Relight: 0.995).
    normals : also write the normal map ``normals.<fmt>`` (or ``normals.dzi``) in the planes'
        layout, as OpenLIME's ``normals`` option loads it; encoding FORMATS.md §7 (JPEG at
        quality 100, RGB, 4:4:4, as Relight's normals task writes it).

    Returns the ``info.json`` path.
    """
    doc, b = encode_web(model, range_quantile=range_quantile, quality=quality, fmt=plane_format)
    ycbcr = doc["colorspace"] == "rgb"
    out = Path(folder)
    if out.exists() and (not out.is_dir() or (any(out.iterdir())
                                               and not (out / "info.json").is_file())):
        # the folder is replaced as a whole: never wipe something that is not a web export
        raise ExportError("exists and is not a web RTI folder; choose another --out "
                          "(an existing web folder is replaced)", path=out)
    with atomic_dir(out) as tmp:

        def put(name: str, rgb: np.ndarray, *, quality: int, ycbcr: bool) -> None:
            if tiled:
                write_dzi(tmp / name, rgb, fmt=plane_format, quality=quality, ycbcr=ycbcr)
            else:
                write_plane(tmp / f"{name}.{plane_format}", rgb, plane_format,
                            quality=quality, ycbcr=ycbcr)

        for j in range(b.shape[-1] // 3):
            put(f"plane_{j}", np.ascontiguousarray(b[..., 3 * j:3 * j + 3]), quality=quality,
                ycbcr=ycbcr)
        if normals:
            from rtiacq.export.maps import encode_normals, model_normals

            put("normals", encode_normals(model_normals(model)), quality=100, ycbcr=False)
        (tmp / "info.json").write_text(_json_text(doc), encoding="utf-8")
    return out / "info.json"


# ------------------------------------------------------------------------------------ reading


def _info_path(path: str | Path) -> Path:
    p = Path(path)
    return p / "info.json" if p.is_dir() else p


def read_info(path: str | Path) -> dict[str, Any]:
    """Load and check an ``info.json``; :class:`FormatError` naming it on any defect."""
    p = _info_path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FormatError("info.json is missing; not a web RTI folder", path=p) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError(f"not valid JSON ({exc})", path=p) from None
    if not isinstance(doc, dict):
        raise FormatError("info.json must hold a JSON object", path=p)
    for key in ("width", "height", "type", "colorspace", "materials"):
        if key not in doc:
            raise FormatError(f"info.json has no {key!r} key", path=p)
    if doc["type"] not in RELIGHT_KEYS and doc["type"] != "bln":
        raise FormatError(f"web RTI type {doc['type']!r} is not supported (ptm, hsh, rbf, bilinear)",
                          path=p)
    if doc["colorspace"] not in MATERIAL_KEYS:
        raise FormatError(f"colour space {doc['colorspace']!r} is not supported "
                          "(rgb, lrgb, mrgb, mycc)", path=p)
    if "nplanes" not in doc and "yccplanes" not in doc:
        raise FormatError("info.json has neither 'nplanes' nor 'yccplanes'", path=p)
    return doc


def _load_planes(folder: Path, n_jpegs: int, fmt: str, size: tuple[int, int]) -> np.ndarray:
    stack = []
    for j in range(n_jpegs):
        flat = folder / f"plane_{j}.{fmt}"
        dzi = folder / f"plane_{j}.dzi"
        if flat.is_file():
            img = read_plane(flat)
        elif dzi.is_file():
            img = read_dzi(dzi)
        else:
            raise FormatError(f"plane {j} is missing (neither plane_{j}.{fmt} nor plane_{j}.dzi); "
                              "the folder is incomplete", path=flat)
        if (img.shape[1], img.shape[0]) != size:
            raise FormatError(f"plane is {img.shape[1]}x{img.shape[0]}, info.json says "
                              f"{size[0]}x{size[1]}", path=flat)
        stack.append(img)
    return np.concatenate(stack, axis=-1)


def _ycc_to_rgb_terms(v: np.ndarray, typ: str, T: int) -> np.ndarray:
    """Relight's ``ycc`` (yptm/yhsh, FORMATS.md §4.4) as the equivalent rgb terms (exact).

    Y of term j is plane 3j; Cb, Cr are planes 1 and 2 (constant in the light):
    R = Y + 1.402(Cr − ½), G = Y − 0.344136(Cb − ½) − 0.714136(Cr − ½), B = Y + 1.772(Cb − ½).
    The constant parts go into term 0, whose basis value is 1 (ptm) or 1/√(2π) (hsh).
    """
    H, W = v.shape[:2]
    y = np.zeros((H, W, T), np.float64)
    y[..., : v[..., 0::3].shape[-1]] = v[..., 0::3]
    cb, cr = v[..., 1].astype(np.float64) - 0.5, v[..., 2].astype(np.float64) - 0.5
    offs = np.stack([1.402 * cr, -0.344136 * cb - 0.714136 * cr, 1.772 * cb], axis=-1)
    w0 = 1.0 if typ == "ptm" else 1.0 / math.sqrt(2 * math.pi)
    out = np.repeat(y[..., None], 3, axis=-1)
    out[:, :, 0, :] += offs / w0
    return out.astype(np.float32)


def _load_basis(doc: dict[str, Any], info: Path, n_dims: int, n_planes: int) -> np.ndarray:
    need = (n_planes + 1) * n_dims * 3
    if "basis" in doc:
        stored = np.asarray(doc["basis"], dtype=np.float64)
        src = info
    else:  # older folders keep it in materials.bin (FORMATS.md §4.1)
        src = info.parent / "materials.bin"
        if not src.is_file():
            raise FormatError("no 'basis' key and no materials.bin; the PCA basis is missing",
                              path=info)
        stored = np.frombuffer(src.read_bytes(), np.uint8).astype(np.float64)
    if stored.size != need:
        raise FormatError(f"basis has {stored.size} values, expected (nplanes+1)·D·3 = {need}",
                          path=src)
    return stored


def read_web(path: str | Path) -> Model:
    """Read a web folder (or its ``info.json``) as a :class:`Model` on the 0–1 scale.

    rbf models carry ``params["interpolation"] = "adaptive"``: they render with current
    OpenLIME's adaptive kernel (:func:`rtiacq.export.render.relight_web`); ``params["sigma"]``
    keeps the file's fixed width for older viewers. ``mycc`` models are turned into the
    equivalent ``mrgb`` basis (exact).
    """
    info = _info_path(path)
    doc = read_info(info)
    cs, typ = doc["colorspace"], ("bilinear" if doc["type"] == "bln" else doc["type"])
    try:
        W, H = int(doc["width"]), int(doc["height"])
        P = int(sum(doc["yccplanes"])) if cs == "mycc" else int(doc["nplanes"])
        if cs == "mycc" and len(doc["yccplanes"]) != 3:
            raise ValueError("yccplanes")
        lights = np.asarray(doc.get("lights", []), dtype=np.float64).reshape(-1, 3)
        if typ == "bilinear":
            int(doc.get("resolution", 0))
    except (TypeError, ValueError, KeyError):
        raise FormatError("width, height, nplanes/yccplanes, lights or resolution is malformed",
                          path=info) from None
    if W <= 0 or H <= 0 or P <= 0:
        raise FormatError(f"size {W}x{H} with {P} planes is not plausible", path=info)
    mat = doc["materials"][0] if doc["materials"] else {}
    try:
        scale = np.asarray(mat["scale"], dtype=np.float64)[:P]
        bias = np.asarray(mat["bias"], dtype=np.float64)[:P]
    except (KeyError, TypeError, ValueError):
        raise FormatError("materials[0] lacks numeric 'scale'/'bias'", path=info) from None
    if len(scale) < P or len(bias) < P:
        raise FormatError(f"materials[0] has {len(scale)} scales for {P} planes", path=info)
    raw = _load_planes(info.parent, math.ceil(P / 3), str(doc.get("format", "jpg")), (W, H))[..., :P]
    if len(lights):
        norm = np.linalg.norm(lights, axis=1, keepdims=True)
        if not np.all(np.isfinite(lights)) or np.any(norm < 1e-4):
            raise FormatError("lights holds a zero or non-finite direction", path=info)
        lights = lights / norm
    params: dict[str, Any] = {"colorspace": cs}
    if "sigma" in doc:
        params["sigma"] = float(doc["sigma"])
    info_d = {"source": str(info), "format": "web", "keys": list(doc.keys())}
    if "pixelSizeInMM" in doc:
        info_d["mm_per_px"] = float(doc["pixelSizeInMM"])
    common = {"lights": lights, "fit_space": "srgb", "size_px": (W, H), "info": info_d}
    if cs == "lrgb":
        if typ != "ptm":
            raise FormatError(f"lrgb {typ} is not supported (only lrgb ptm)", path=info)
        lum = dequantise_web(raw[..., 3:], scale[3:], bias[3:])
        params.update(terms=lum.shape[-1])
        # Relight's rule: the base colour is the raw byte of planes 0–2 (FORMATS.md §8)
        return Model(model="lptm", params=params, coeffs=lum[..., None],
                     chroma=raw[..., :3].astype(np.float32) / 255.0, **common)
    v = dequantise_web(raw, scale, bias)
    if typ in ("ptm", "hsh"):
        if cs not in ("rgb", "ycc"):
            raise FormatError(f"{typ} with colour space {cs} is not supported", path=info)
        T = math.ceil(P / 3)
        params.update(terms=T)
        if typ == "hsh":
            params["theta_clamp_rad"] = HSH_CLAMP_OPENLIME
        if cs == "ycc":
            coeffs = _ycc_to_rgb_terms(v, typ, T)
            params.update(colorspace="rgb", stored_colorspace="ycc")
        else:
            coeffs = v.reshape(H, W, T, 3)
        return Model(model=typ, params=params, coeffs=np.ascontiguousarray(coeffs), **common)
    # rbf / bilinear
    if typ == "rbf":
        D = len(lights)
        if D == 0:
            raise FormatError("an rbf model needs 'lights'", path=info)
        params["interpolation"] = "adaptive"
    else:
        if "resolution" not in doc:
            raise FormatError("a bilinear model needs 'resolution'", path=info)
        D = int(doc["resolution"]) ** 2
        params["grid"] = int(doc["resolution"])
    if "range" not in mat:
        raise FormatError(f"materials[0] has no 'range' ({cs} needs it)", path=info)
    stored = _load_basis(doc, info, D, P)
    mean, basis = decode_basis(stored, np.asarray(mat["range"], np.float64), D, P)
    if cs == "mycc":
        mean, basis = mycc_to_mrgb(mean, basis, int(doc["yccplanes"][1]))
        params.update(yccplanes=[int(x) for x in doc["yccplanes"]], colorspace="mrgb",
                      stored_colorspace="mycc")
    params["planes"] = P
    return Model(model=typ, params=params, coeffs=v[..., None], basis=basis.astype(np.float32),
                 mean=mean.astype(np.float32), **common)
