"""Deep Zoom tiling in the Relight/OpenLIME ``deepzoom`` layout (FORMATS.md §5).

``<name>.dzi`` (the seven lines Relight writes) and ``<name>_files/<level>/<col>_<row>.<fmt>``;
256 px tiles, no overlap, levels ``0 … n−1`` with ``n = max(1, ceil(log2(M/256)) + 1)``, level
``L`` of size ``W >> (n−1−L)`` × ``H >> (n−1−L)`` (floor halving), level 0 a single tile.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from rtiacq.core.atomic import write_text_atomic
from rtiacq.core.errors import FormatError
from rtiacq.export._planes import decode_plane, write_plane

TILE_PX = 256


def level_count(width: int, height: int, *, tile_px: int = TILE_PX) -> int:
    """OpenLIME's ``ceil(log2(M/T)) + 1`` levels (at least 1), M = max(W, H)."""
    m = max(width, height)
    if m <= tile_px:
        return 1
    return max(1, math.ceil(math.log2(m / tile_px)) + 1)


def level_sizes(width: int, height: int, *, tile_px: int = TILE_PX) -> list[tuple[int, int]]:
    """(w, h) of levels 0 … n−1 (floor halving from the full size, the last is full size)."""
    n = level_count(width, height, tile_px=tile_px)
    return [(max(1, width >> (n - 1 - L)), max(1, height >> (n - 1 - L))) for L in range(n)]


def dzi_text(width: int, height: int, *, fmt: str = "jpg", tile_px: int = TILE_PX) -> str:
    """The seven ``.dzi`` lines Relight's ``DeepZoom::finalizeMetadata`` writes (LF)."""
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<Image xmlns="http://schemas.microsoft.com/deepzoom/2008"\n'
            f'  Format="{fmt}"\n'
            '  Overlap="0"\n'
            f'  TileSize="{tile_px}">\n'
            f'  <Size Height="{height}" Width="{width}"/>\n'
            '</Image>\n')


def _halve(img: np.ndarray) -> np.ndarray:
    h, w = img.shape[0] // 2, img.shape[1] // 2
    a = img[: 2 * h, : 2 * w].astype(np.uint16)
    s = a[0::2, 0::2] + a[1::2, 0::2] + a[0::2, 1::2] + a[1::2, 1::2]
    return ((s + 2) // 4).astype(np.uint8)


def write_dzi(base: str | Path, rgb: np.ndarray, *, fmt: str = "jpg", quality: int = 95,
              ycbcr: bool = True, tile_px: int = TILE_PX) -> Path:
    """Tile an (H, W, 3) uint8 image as ``base.dzi`` + ``base_files/``; returns the ``.dzi`` path.

    Levels are made by 2×2 box averaging with floor halving. Each file is written atomically;
    callers wanting an all-or-nothing folder write into :func:`rtiacq.core.atomic.atomic_dir`.
    """
    base = Path(base)
    H, W = rgb.shape[:2]
    sizes = level_sizes(W, H, tile_px=tile_px)
    levels = [rgb]
    for _ in range(len(sizes) - 1):
        levels.append(_halve(levels[-1]))
    levels.reverse()
    files = base.parent / f"{base.name}_files"
    for L, img in enumerate(levels):
        assert (img.shape[1], img.shape[0]) == sizes[L]
        d = files / str(L)
        d.mkdir(parents=True, exist_ok=True)
        h, w = img.shape[:2]
        for c in range(math.ceil(w / tile_px)):
            for r in range(math.ceil(h / tile_px)):
                tile = img[r * tile_px:(r + 1) * tile_px, c * tile_px:(c + 1) * tile_px]
                write_plane(d / f"{c}_{r}.{fmt}", tile, fmt, quality=quality, ycbcr=ycbcr)
    dzi = base.parent / f"{base.name}.dzi"
    write_text_atomic(dzi, dzi_text(W, H, fmt=fmt, tile_px=tile_px))
    return dzi


def read_dzi_header(path: str | Path) -> dict:
    """Parse a ``.dzi``: ``{"format", "tile_px", "overlap", "width", "height"}`` (XML, any layout)."""
    p = Path(path)
    try:
        root = ET.fromstring(p.read_bytes())
    except FileNotFoundError:
        raise FormatError("deep zoom descriptor is missing", path=p) from None
    except ET.ParseError as exc:
        raise FormatError(f"not a valid .dzi XML file ({exc})", path=p) from None
    if not root.tag.endswith("Image"):
        raise FormatError(f"root element is {root.tag!r}, expected Image", path=p)
    size = next((e for e in root if e.tag.endswith("Size")), None)
    try:
        return {"format": root.attrib["Format"], "tile_px": int(root.attrib["TileSize"]),
                "overlap": int(root.attrib.get("Overlap", "0")),
                "width": int(size.attrib["Width"]), "height": int(size.attrib["Height"])}
    except (KeyError, ValueError, AttributeError):
        raise FormatError("the .dzi lacks Format, TileSize or Size Width/Height", path=p) from None


def read_dzi(path: str | Path) -> np.ndarray:
    """Reassemble the full-resolution level of a deep zoom image; (H, W, 3) uint8.

    Missing or wrongly sized tiles raise :class:`FormatError` naming the tile.
    """
    p = Path(path)
    hdr = read_dzi_header(p)
    W, H, T, ov, fmt = hdr["width"], hdr["height"], hdr["tile_px"], hdr["overlap"], hdr["format"]
    n = level_count(W, H, tile_px=T)
    folder = p.parent / f"{p.stem}_files" / str(n - 1)
    out = np.zeros((H, W, 3), dtype=np.uint8)
    for c in range(math.ceil(W / T)):
        for r in range(math.ceil(H / T)):
            tp = folder / f"{c}_{r}.{fmt}"
            if not tp.is_file():
                raise FormatError("deep zoom tile is missing; the pyramid is incomplete", path=tp)
            tile = decode_plane(tp.read_bytes(), source=tp)
            x0, y0 = c * T, r * T
            w, h = min(T, W - x0), min(T, H - y0)
            ox = ov if c > 0 else 0
            oy = ov if r > 0 else 0
            if tile.shape[0] < oy + h or tile.shape[1] < ox + w:
                raise FormatError(f"tile is {tile.shape[1]}x{tile.shape[0]}, expected at least "
                                  f"{ox + w}x{oy + h}", path=tp)
            out[y0:y0 + h, x0:x0 + w] = tile[oy:oy + h, ox:ox + w]
    return out
