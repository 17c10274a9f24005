"""`.lp` light-position files: a forgiving reader that reports every defect, a canonical writer.

FORMATS.md §1. The reader accepts everything Relight accepts and warns on everything another
tool would mishandle (§1.4); errors raise :class:`FormatError` with the file and line, warnings
are kept as :class:`LpMessage` and also emitted with ``warnings.warn(..., RtiacqWarning)`` as
``file:line: warning: text``. The writer produces the canonical form of §1.3.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rtiacq.core.atomic import write_text_atomic
from rtiacq.core.errors import FormatError, RtiacqWarning

#: Norm tolerance before a vector is called non-unit (FORMATS.md §1.4).
UNIT_TOLERANCE = 1e-3
#: Below this norm a vector is an error.
MIN_NORM = 1e-4
#: Vectors closer to unit than this are kept exactly as read (6-decimal rounding of a unit
#: vector stays within 0.87e-6), so what rtiacq writes reads back and re-writes byte for byte.
_KEEP_AS_READ = 2e-6
_RTIBUILDER_NUMBER = re.compile(r"-?0\.[0-9]+")
_IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".tif", ".tiff"}


@dataclass(frozen=True)
class LpMessage:
    """One defect: 1-based ``line`` (1 = count line), ``level`` error|warning|info, ``text``."""

    line: int
    level: str
    text: str

    def format(self, path: str | os.PathLike) -> str:
        """``file:line: level: text``."""
        return f"{path}:{self.line}: {self.level}: {self.text}"


@dataclass(frozen=True, eq=False)
class LpFile:
    """A parsed `.lp` file.

    Attributes
    ----------
    path : str
    names : list of str
        File names as written (backslashes kept); ``""`` for a directions-only file.
    directions : ndarray
        (N, 3) float64 unit vectors, x right, y up, z toward the camera.
    messages : list of LpMessage
        Warnings and infos, in line order.
    lines : tuple of int
        The 1-based line of each entry.
    count : int or None
        The count line's value (None for a directions-only file).
    directions_only : bool
        True for the CCeH form (no count line, no names; FORMATS.md §1.5).
    """

    path: str
    names: list[str]
    directions: np.ndarray
    messages: list[LpMessage] = field(default_factory=list)
    lines: tuple[int, ...] = ()
    count: int | None = None
    directions_only: bool = False

    def warnings(self) -> list[LpMessage]:
        """The warning-level messages."""
        return [m for m in self.messages if m.level == "warning"]


def _number(tok: str) -> float | None:
    try:
        v = float(tok)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def base_stem(name: str) -> str:
    """Case-folded file stem of ``name`` (folders, either slash, and extension dropped)."""
    base = re.split(r"[\\/]", name)[-1]
    stem, dot, _ = base.rpartition(".")
    return (stem if dot else base).casefold()


def _stems_near(folder: Path) -> set[str]:
    stems: set[str] = set()
    for d in (folder, folder / "frames"):
        try:
            for p in d.iterdir():
                if p.is_file():
                    stems.add(base_stem(p.name))
        except OSError:
            continue
    return stems


class _Reader:
    def __init__(self, path: Path) -> None:
        self.path = path
        self.messages: list[LpMessage] = []

    def msg(self, line: int, level: str, text: str) -> None:
        self.messages.append(LpMessage(line, level, text))

    def error(self, line: int, text: str) -> FormatError:
        return FormatError(text, path=self.path, line=line)


def read_lp(path: str | os.PathLike, *, check_names: bool = True,
            emit_warnings: bool = True) -> LpFile:
    """Read an `.lp` file (any variant of FORMATS.md §1.4–§1.5).

    Parameters
    ----------
    path : path-like
        The file.
    check_names : bool
        Warn on names that are not next to the `.lp` (or in its ``frames/`` subfolder).
    emit_warnings : bool
        Also emit each warning with ``warnings.warn(..., RtiacqWarning)``.

    Returns
    -------
    LpFile
        Names, unit directions (N, 3) float64 (normalised where the file's are not), messages.

    Raises
    ------
    FormatError
        Unreadable count, a line with fewer than 4 tokens, an unparsable number, a vector of
        norm < 1e-4; the message gives file and line.
    """
    p = Path(path)
    rd = _Reader(p)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise FormatError(f"cannot read .lp file: {exc.strerror or exc}", path=p) from None
    if raw.startswith(b"\xef\xbb\xbf"):
        rd.msg(1, "warning", "UTF-8 byte-order mark (breaks NeuralRTI)")
        raw = raw[3:]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
        rd.msg(1, "warning", "not UTF-8; read as Latin-1")
    if "\r" in text:
        first_cr = text[: text.index("\r")].count("\n") + 1
        rd.msg(first_cr, "warning", "CR line ends (CRLF); rtiacq writes LF only")
    lines = [ln.rstrip("\r") for ln in text.split("\n")]
    while lines and not lines[-1].strip():
        lines.pop()  # trailing blank lines are ignored (every reader does)
    if not lines:
        raise rd.error(1, "empty .lp file; expected a count line then 'name x y z' lines")

    head = lines[0]
    head_tokens = head.split()
    if len(head_tokens) == 3 and all(_number(t) is not None for t in head_tokens):
        result = _read_directions_only(rd, lines)
    else:
        result = _read_counted(rd, lines, check_names=check_names)
    messages = sorted(rd.messages, key=lambda m: m.line)
    if emit_warnings:
        for m in messages:
            if m.level == "warning":
                warnings.warn(m.format(p), RtiacqWarning, stacklevel=2)
    names, dirs, entry_lines, count, donly = result
    return LpFile(str(p), names, dirs, messages, tuple(entry_lines), count, donly)


def _read_directions_only(rd: _Reader, lines: list[str]):
    rows, entry_lines = [], []
    for i, ln in enumerate(lines, start=1):
        toks = ln.split()
        if not toks:
            rd.msg(i, "warning", "blank line inside the list")
            continue
        vals = [_number(t) for t in toks]
        if len(toks) != 3 or any(v is None for v in vals):
            raise rd.error(i, f"expected 'x y z' like line 1 of this directions-only file, "
                              f"got {ln.strip()!r}")
        rows.append(vals)
        entry_lines.append(i)
    rd.msg(1, "warning", f"no count line and no names: read as a directions-only dome file "
                         f"of {len(rows)} lights, matched to frames by order (Relight and "
                         f"NeuralRTI reject this form)")
    dirs = _check_vectors(rd, np.array(rows, dtype=np.float64), entry_lines)
    return [""] * len(rows), dirs, entry_lines, None, True


def _read_counted(rd: _Reader, lines: list[str], *, check_names: bool):
    head = lines[0]
    try:
        count = int(head.strip())
    except ValueError:
        raise rd.error(1, f"count line {head.strip()!r} is not an integer; the first line "
                          f"must be the number of lights") from None
    if count <= 0:
        raise rd.error(1, f"count {count} must be at least 1")
    if count > 1000:
        rd.msg(1, "warning", f"count {count} > 1000 (Relight refuses more than 1000 lights)")
    if head != head.strip():
        rd.msg(1, "warning", "white space around the count (may break strict readers)")

    data: list[tuple[int, str]] = []
    for i, ln in enumerate(lines[1:], start=2):
        s = ln.strip()
        if not s:
            rd.msg(i, "warning", "blank line inside the list (breaks Relight and NeuralRTI)")
        elif s.startswith("#"):
            rd.msg(i, "warning", "comment line (Relight and NeuralRTI parse it as data)")
        else:
            data.append((i, ln))
    if len(data) != count:
        rd.msg(data[count][0] if len(data) > count else 1, "warning",
               f"count line says {count} but there are {len(data)} entries; using the first "
               f"{min(count, len(data))}")
    used, extra = data[:count], data[count:]

    names, rows, entry_lines = [], [], []
    nonstd_first, nonstd_n = None, 0
    flagged_ws = flagged_tab = False
    for i, ln in used:
        if "\t" in ln and not flagged_tab:
            rd.msg(i, "warning", "TAB separator (NeuralRTI expects single spaces)")
            flagged_tab = True
        if ln != ln.strip() and not flagged_ws:
            rd.msg(i, "warning", "leading or trailing white space (trailing space breaks "
                                 "Relight)")
            flagged_ws = True
        toks = ln.split()
        if len(toks) < 4:
            raise rd.error(i, f"expected 'name x y z', got {len(toks)} token(s) "
                              f"{ln.strip()!r}")
        vals = [_number(t) for t in toks[-3:]]
        if any(v is None for v in vals):
            bad = next(t for t, v in zip(toks[-3:], vals, strict=True) if v is None)
            raise rd.error(i, f"cannot read number {bad!r} in {ln.strip()!r}")
        name = " ".join(toks[:-3])
        if len(toks) > 4:
            if _number(toks[-4]) is not None:
                rd.msg(i, "warning", f"possible extra column: {len(toks)} tokens and the 4th "
                                     f"from the end is a number (Relight then misreads it)")
            else:
                rd.msg(i, "warning", f"name with spaces {name!r} (breaks NeuralRTI)")
        if not all(_RTIBUILDER_NUMBER.fullmatch(t) for t in toks[-3:]):
            nonstd_n += 1
            nonstd_first = nonstd_first or i
        names.append(name)
        rows.append(vals)
        entry_lines.append(i)
    if nonstd_n:
        rd.msg(nonstd_first, "info", f"{nonstd_n} entr{'y' if nonstd_n == 1 else 'ies'} with "
                                     f"numbers not in 0.ddd / -0.ddd form (RTIBuilder drops "
                                     f"them)")
    dirs = _check_vectors(rd, np.array(rows, dtype=np.float64).reshape(-1, 3), entry_lines)
    _check_names(rd, names, entry_lines, extra, check_names=check_names)
    return names, dirs, entry_lines, count, False


def _check_vectors(rd: _Reader, v: np.ndarray, entry_lines: list[int]) -> np.ndarray:
    norms = np.linalg.norm(v, axis=1)
    for k in np.flatnonzero(norms < MIN_NORM):
        raise rd.error(entry_lines[k], "light direction too close to the origin "
                                       f"(norm {norms[k]:.2g})")
    off = np.flatnonzero(np.abs(norms - 1) > UNIT_TOLERANCE)
    if off.size:
        rd.msg(entry_lines[off[0]], "warning",
               f"{off.size} non-unit vector(s), norms {norms[off].min():.3f}–"
               f"{norms[off].max():.3f}; normalised")
    neg = np.flatnonzero(v[:, 2] < 0)
    for k in neg[:3]:
        rd.msg(entry_lines[k], "warning", f"lz < 0 ({v[k, 2]:g}): light below the horizon")
    if neg.size > 3:
        rd.msg(entry_lines[neg[3]], "warning", f"{neg.size - 3} more entries with lz < 0")
    keep = np.abs(norms - 1) <= _KEEP_AS_READ
    return np.where(keep[:, None], v, v / norms[:, None])


def _check_names(rd: _Reader, names: list[str], entry_lines: list[int],
                 extra: list[tuple[int, str]], *, check_names: bool) -> None:
    seen: dict[str, int] = {}
    for name, ln in zip(names, entry_lines, strict=True):
        key = name.casefold()
        if key in seen:
            rd.msg(ln, "warning", f"duplicate name {name!r} (first on line {seen[key]})")
        else:
            seen[key] = ln
    keys = [n.replace("\\", "/").casefold() for n in names]
    for k in range(1, len(keys)):
        if keys[k] < keys[k - 1]:
            rd.msg(entry_lines[k], "warning", "names not in sorted order (Relight and "
                                              "NeuralRTI associate lights by sorted order)")
            break
    if not check_names:
        return
    stems = _stems_near(rd.path.parent)
    listed = [(ln, n) for n, ln in zip(names, entry_lines, strict=True)]
    listed += [(ln, (line.split() or [""])[0]) for ln, line in extra]
    missing = [(ln, n) for ln, n in listed if base_stem(n) not in stems]
    if len(missing) <= 3:
        for ln, n in missing:
            rd.msg(ln, "warning", f"{n!r} not found next to the .lp")
    else:
        rd.msg(missing[0][0], "warning", f"{len(missing)} of {len(listed)} names not found "
                                         f"next to the .lp (first {missing[0][1]!r})")


# ---------------------------------------------------------------- writing

def _fmt(x: float) -> str:
    s = f"{x:.6f}"
    if s == "1.000000":
        return "0.999999"  # RTIBuilder reads only 0.ddd / -0.ddd
    if s == "-1.000000":
        return "-0.999999"
    return s


def format_lp(names: Sequence[str], directions: np.ndarray) -> str:
    """The canonical `.lp` text (FORMATS.md §1.3) for ``names`` and (N, 3) ``directions``.

    Directions are normalised (unless already unit to 2e-6); names must be non-empty and free of white space
    (backslashes become ``/``).
    """
    d = np.asarray(directions, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] != 3 or d.shape[0] != len(names):
        raise ValueError(f"need (N, 3) directions for {len(names)} names, got {d.shape}")
    norms = np.linalg.norm(d, axis=1)
    if np.any(~np.isfinite(norms)) or np.any(norms < MIN_NORM):
        raise ValueError("every direction must be finite and non-zero")
    # the reader's rule: vectors unit to 2e-6 are kept as given, so a re-write is byte-stable
    d = np.where((np.abs(norms - 1) <= _KEEP_AS_READ)[:, None], d, d / norms[:, None])
    out = [f"{len(names)}\n"]
    for name, (x, y, z) in zip(names, d, strict=True):
        n = str(name).replace("\\", "/")
        if not n or any(c.isspace() for c in n):
            raise ValueError(f"lp names must be non-empty without white space: {name!r}")
        out.append(f"{n} {_fmt(x)} {_fmt(y)} {_fmt(z)}\n")
    return "".join(out)


def write_lp(path: str | os.PathLike, names: Sequence[str], directions: np.ndarray) -> None:
    """Write the canonical `.lp` atomically (LF, no BOM, ``%.6f``, count line first)."""
    write_text_atomic(path, format_lp(names, directions))
