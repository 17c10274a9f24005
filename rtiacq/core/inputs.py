"""Input folders: which files are the frames, which `.lp` gives the lights, how they match.

Exactly INTERFACES.md §1: frames from ``DIR/frames/`` or ``DIR``; the `.lp` chosen as
``--lp``, ``lights.lp``, ``dirs.lp``, the only ``*.lp``; names matched case-insensitively on
base names ignoring folders and extension, else by sorted order with a warning, else an error
naming the file and line of the first entry that does not fit. A folder written by
``rtiacq calibrate`` (it holds ``calibration.json``) supplies ``lights.lp`` and
``lightfield.npz``.
"""

from __future__ import annotations

import hashlib
import os
import re
import warnings
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rtiacq.core.errors import FormatError, InputError, RtiacqWarning
from rtiacq.core.imageio import RAW_EXTENSIONS, encoding_of, image_size, is_image
from rtiacq.core.lp import LpFile, base_stem, read_lp

LP_PREFERENCE = ("lights.lp", "dirs.lp")


@dataclass(frozen=True, eq=False)
class InputSet:
    """What :func:`find_input` found.

    Attributes
    ----------
    folder : Path
        The folder the frames are in (``DIR`` or ``DIR/frames``).
    frame_paths : list of Path
        The frames, in light order when an `.lp` is used, else sorted by name.
    lp_path : Path or None
    directions : ndarray or None
        (N, 3) float64 unit vectors, one per frame, or None without an `.lp`.
    matched_by : {"name", "order"} or None
    ignored : list of Path
        Images next to the frames that are not frames (crops, normal maps, odd sizes).
    encoding : {"srgb", "linear"}
        Pixel encoding of the frames (from the first frame; INTERFACES.md §1).
    notes : list of str
        Every choice made, for the terminal and the stage's JSON.
    size_px : tuple of int
        (W, H) of every frame.
    lp : LpFile or None
        The parsed `.lp`.
    lightfield_path : Path or None
        ``lightfield.npz`` of a calibration folder.
    calibration : dict or None
        Its ``calibration.json``.
    """

    folder: Path
    frame_paths: list[Path]
    lp_path: Path | None
    directions: np.ndarray | None
    matched_by: str | None
    ignored: list[Path]
    encoding: str
    notes: list[str] = field(default_factory=list)
    size_px: tuple[int, int] = (0, 0)
    lp: LpFile | None = None
    lightfield_path: Path | None = None
    calibration: dict | None = None

    @property
    def names(self) -> list[str]:
        """Frame file names (no folder)."""
        return [p.name for p in self.frame_paths]


def _kind(p: Path) -> str:
    ext = p.suffix.lower()
    if ext in (".jpg", ".jpeg"):
        return "jpeg"
    if ext in (".tif", ".tiff"):
        return "tiff"
    return "raw" if ext in RAW_EXTENSIONS else ext.lstrip(".")


def list_images(folder: Path) -> list[Path]:
    """Image files directly in ``folder`` (not recursive, no hidden files), sorted by name."""
    try:
        entries = sorted(folder.iterdir(), key=lambda p: p.name)
    except OSError as exc:
        raise InputError(f"cannot list folder: {exc.strerror or exc}", path=folder) from None
    return [p for p in entries if p.is_file() and not p.name.startswith(".") and is_image(p)]


def _choose_lp(root: Path, lp: str | os.PathLike | None, notes: list[str], *,
               band: str | None = None) -> Path | None:
    if lp is None and band is not None and (root / f"{band}.lp").is_file():
        notes.append(f"lights from {band}.lp (band {band})")
        return root / f"{band}.lp"
    if lp is not None:
        p = Path(lp)
        if not p.is_file():
            raise InputError("light file given with --lp not found", path=p)
        notes.append(f"lights from {p} (--lp)")
        return p
    for name in LP_PREFERENCE:
        if (root / name).is_file():
            notes.append(f"lights from {name}")
            return root / name
    cands = sorted(p for p in root.glob("*.lp") if p.is_file())
    if len(cands) == 1:
        notes.append(f"lights from {cands[0].name} (the only .lp)")
        return cands[0]
    if len(cands) > 1:
        raise InputError(f"several light files and none is lights.lp or dirs.lp: "
                         f"{', '.join(p.name for p in cands)}; pick one with --lp", path=root)
    return None


def _size_groups(paths: list[Path]) -> dict[Path, tuple[int, int]]:
    return {p: image_size(p) for p in paths}


def _odd_sizes_error(folder: Path, sizes: dict[Path, tuple[int, int]],
                     majority: tuple[int, int] | None) -> InputError:
    odd = [p for p, s in sizes.items() if s != majority] if majority else list(sizes)
    shown = ", ".join(f"{p.name} ({s[0]}x{s[1]})" for p, s in
                      ((p, sizes[p]) for p in odd[:8]))
    more = f" and {len(odd) - 8} more" if len(odd) > 8 else ""
    ref = f"; most frames are {majority[0]}x{majority[1]}" if majority else ""
    return InputError(f"mismatched frame sizes: {shown}{more}{ref}; remove or resize them",
                      path=folder)


def _calibration_folder(root: Path, notes: list[str]) -> tuple[Path, dict, Path | None]:
    """Frames folder, calibration document and light-field path of a calibrate output."""
    from rtiacq.core.jsonio import read_json

    doc = read_json(root / "calibration.json")
    stack = doc.get("stack") or {}
    lf = root / "lightfield.npz"
    if stack.get("written"):
        frames = root / str(stack.get("folder", "frames"))
        notes.append("calibration folder: corrected frames from its frames/")
    else:
        src = (doc.get("input") or {}).get("folder")
        if not src:
            raise FormatError("calibration.json has no input.folder and no written stack",
                              path=root / "calibration.json")
        frames = Path(src) if Path(src).is_absolute() else (root / src)
        notes.append(f"calibration folder: frames from its input folder {frames}")
    return frames, doc, (lf if lf.is_file() else None)


def _verify_checksums(doc: dict, paths: list[Path], cal_path: Path) -> None:
    want = {f.get("name"): f.get("sha256") for f in (doc.get("input") or {}).get("frames", [])
            if isinstance(f, dict)}
    for p in paths:
        digest = want.get(p.name)
        if not digest:
            continue
        h = hashlib.sha256()
        with open(p, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
        if h.hexdigest() != digest:
            raise InputError(f"frame {p.name} changed since calibration (sha256 differs); "
                             f"recalibrate", path=cal_path)


def find_input(dir: str | os.PathLike, *, lp: str | os.PathLike | None = None,
               space: str = "auto", band: str | None = None,
               verify_checksums: bool = True) -> InputSet:
    """Find the frames and lights of an input folder (INTERFACES.md §1).

    Parameters
    ----------
    dir : path-like
        The input folder (``DIR``), or a folder written by ``rtiacq calibrate``.
    lp : path-like, optional
        An explicit light file (``--lp``).
    space : {"auto", "srgb", "linear"}
        Encoding of 16-bit PNG/TIFF frames (``--input-space``); 8-bit is always sRGB, RAW
        always linear.
    band : str, optional
        In a multi-band session folder, take the lights of ``<band>.lp`` (``--band``) when
        it exists; otherwise the usual choice.
    verify_checksums : bool
        For a calibration folder, check the frames' sha256 against ``calibration.json``.

    Raises
    ------
    InputError
        No frames; several `.lp` candidates; mismatched frame sizes; an `.lp` that does not
        fit the folder (file and line of the first entry that does not fit).
    FormatError
        A malformed `.lp`.
    """
    root = Path(dir)
    if not root.is_dir():
        raise InputError("input folder not found", path=root)
    notes: list[str] = []
    calibration = lightfield_path = None
    if (root / "calibration.json").is_file():
        folder, calibration, lightfield_path = _calibration_folder(root, notes)
        if lp is None and (root / "lights.lp").is_file():
            lp = root / "lights.lp"
    elif (root / "frames").is_dir():
        folder = root / "frames"
        notes.append("frames from frames/")
    else:
        folder = root
    images = list_images(folder)
    if not images:
        raise InputError("no images (.jpg .png .tif or camera RAW) in the folder", path=folder)
    lp_path = _choose_lp(root, lp, notes, band=band)
    if lp_path is None and folder != root:
        lp_path = _choose_lp(folder, None, notes)

    if lp_path is None:
        frames, ignored, sizes = _frames_without_lp(folder, images, notes)
        directions, matched_by, lpf = None, None, None
    else:
        near = calibration is None and lp_path.parent.resolve() in (root.resolve(),
                                                                    folder.resolve())
        lpf = read_lp(lp_path, check_names=near)
        frames, directions, matched_by = _match(lpf, images, folder, notes)
        chosen = set(frames)
        ignored = [p for p in images if p not in chosen]
        sizes = _size_groups(frames)
        counts = Counter(sizes.values())
        if len(counts) > 1:
            raise _odd_sizes_error(folder, sizes, counts.most_common(1)[0][0])
    if calibration is not None and verify_checksums:
        _verify_checksums(calibration, frames, root / "calibration.json")
    no_light = (calibration or {}).get("no_light") or []
    if no_light:
        names = ", ".join(str(n) for n in no_light[:6]) + (" …" if len(no_light) > 6 else "")
        warnings.warn(f"{root / 'calibration.json'}: skipping {len(no_light)} frame(s) with no "
                      f"light (every sphere in shadow): {names}", RtiacqWarning, stacklevel=2)
        notes.append(f"skipped {len(no_light)} frame(s) without a light: {names}")
    if ignored:
        notes.append(f"ignored {len(ignored)} image(s): "
                     f"{', '.join(p.name for p in ignored[:6])}"
                     f"{' …' if len(ignored) > 6 else ''}")
    encoding = encoding_of(frames[0], space=space)
    notes.append(f"{len(frames)} frames, {encoding} encoded")
    size = next(iter(sizes.values()))
    return InputSet(folder, frames, lp_path, directions, matched_by, ignored, encoding,
                    notes, size, lpf, lightfield_path, calibration)


def _frames_without_lp(folder: Path, images: list[Path], notes: list[str]):
    sizes = _size_groups(images)
    groups = Counter((sizes[p], _kind(p)) for p in images)
    (best_size, best_kind), n = groups.most_common(1)[0]
    tied = [g for g, c in groups.items() if c == n]
    if len(tied) > 1 or n * 3 < 2 * len(images):
        raise _odd_sizes_error(folder, sizes, best_size if len(tied) == 1 else None)
    frames = [p for p in images if sizes[p] == best_size and _kind(p) == best_kind]
    chosen = set(frames)
    ignored = [p for p in images if p not in chosen]
    notes.append(f"no .lp: frames are the {n} {best_kind} images of {best_size[0]}x"
                 f"{best_size[1]}")
    return frames, ignored, {p: sizes[p] for p in frames}


def _resolve(name: str, by_name: dict[str, list[Path]], by_stem: dict[str, list[Path]]):
    base = re.split(r"[\\/]", name)[-1].casefold()
    hits = by_name.get(base) or by_stem.get(base_stem(name)) or []
    return hits[0] if len(hits) == 1 else None


def _match(lpf: LpFile, images: list[Path], folder: Path, notes: list[str]):
    by_name: dict[str, list[Path]] = {}
    by_stem: dict[str, list[Path]] = {}
    for p in images:
        by_name.setdefault(p.name.casefold(), []).append(p)
        by_stem.setdefault(base_stem(p.name), []).append(p)
    resolved = [None if lpf.directions_only else _resolve(n, by_name, by_stem)
                for n in lpf.names]
    if all(r is not None for r in resolved) and len(set(resolved)) == len(resolved):
        notes.append("lights matched to frames by name")
        return list(resolved), lpf.directions, "name"
    n_lp, n_img = len(lpf.names), len(images)
    if n_lp == n_img:
        why = ("the .lp has no names" if lpf.directions_only
               else "not every .lp name is a frame")
        msg = (f"{lpf.path}: lights matched to the {n_img} frames by sorted order ({why}); "
               f"check that the order is right")
        warnings.warn(msg, RtiacqWarning, stacklevel=3)
        notes.append(f"lights matched to frames by sorted order ({why})")
        return list(images), lpf.directions, "order"
    if not lpf.directions_only:
        k = next(i for i, r in enumerate(resolved) if r is None) if None in resolved else None
        if k is not None:
            raise InputError(f"{lpf.names[k]!r} matches no frame in {folder}, and the .lp has "
                             f"{n_lp} entries for {n_img} images; fix the .lp or pass --lp",
                             path=lpf.path, line=lpf.lines[k])
        dup = next(i for i, r in enumerate(resolved) if resolved.index(r) != i)
        raise InputError(f"{lpf.names[dup]!r} names the same frame as an earlier entry",
                         path=lpf.path, line=lpf.lines[dup])
    line = lpf.lines[n_img] if n_lp > n_img else lpf.lines[-1]
    raise InputError(f"the .lp has {n_lp} lights for {n_img} images and no names to match "
                     f"them; fix the .lp or pass --lp", path=lpf.path, line=line)
