"""JSON files of rtiacq: ``format_version`` stamped on write, checked on read."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from rtiacq.core.atomic import write_text_atomic
from rtiacq.core.errors import FormatError, InputError, VersionError

FORMAT_VERSION = "1.0"


def json_default(obj: Any) -> Any:
    """``default=`` hook for :func:`json.dumps`: numpy arrays and scalars, paths as strings."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


def write_json(path: str | os.PathLike, doc: dict, *, indent: int = 2) -> None:
    """Write ``doc`` atomically as UTF-8 JSON, adding ``"format_version": "1.0"`` if absent.

    numpy arrays and scalars are written as lists and numbers. The dict passed in is not
    modified.
    """
    out = dict(doc)
    out.setdefault("format_version", FORMAT_VERSION)
    if list(out)[0] != "format_version":
        out = {"format_version": out.pop("format_version"), **out}
    text = json.dumps(out, indent=indent, default=json_default, ensure_ascii=False) + "\n"
    write_text_atomic(path, text)


def parse_version(text: Any, *, path: str | os.PathLike | None = None) -> tuple[int, int]:
    """``"MAJOR.MINOR"`` → ``(major, minor)``; a malformed value is a :class:`FormatError`."""
    try:
        major, minor = str(text).split(".")
        return int(major), int(minor)
    except ValueError:
        raise FormatError(f"format_version {text!r} is not MAJOR.MINOR", path=path) from None


def read_json(path: str | os.PathLike, *, reads_major: int = 1) -> dict:
    """Read an rtiacq JSON file and check its ``format_version``.

    Parameters
    ----------
    path : path-like
        The file.
    reads_major : int
        The MAJOR version this reader understands; any MINOR of it is accepted.

    Returns
    -------
    dict
        The document (a missing ``format_version`` is accepted as the current one).

    Raises
    ------
    InputError
        The file is missing or unreadable.
    FormatError
        It is not a JSON object.
    VersionError
        Its MAJOR version is higher than ``reads_major``.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise InputError(f"cannot read JSON file: {exc.strerror or exc}", path=p) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f"not valid JSON: {exc.msg} (column {exc.colno})", path=p,
                          line=exc.lineno) from None
    if not isinstance(doc, dict):
        raise FormatError("expected a JSON object at the top level", path=p)
    if "format_version" in doc:
        major, _minor = parse_version(doc["format_version"], path=p)
        if major > reads_major:
            raise VersionError(
                f"format_version {doc['format_version']} is newer than this rtiacq reads "
                f"({reads_major}.x); upgrade rtiacq", path=p)
    return doc
