"""The error family: every failure a user can cause is an :class:`RtiacqError`.

A message names the file (and line, for text formats) and says what to do. The CLI
prints it on one line and exits 2. ``ValueError`` stays for programmer mistakes.
"""

from __future__ import annotations

from pathlib import Path


class RtiacqError(Exception):
    """Base of every user-fixable error."""

    def __init__(self, message: str, *, path: str | Path | None = None, line: int | None = None,
                 hint: str | None = None) -> None:
        self.path = None if path is None else str(path)
        self.line = line
        self.hint = hint
        self.detail = message
        super().__init__(self._compose())

    def _compose(self) -> str:
        where = ""
        if self.path is not None:
            where = self.path if self.line is None else f"{self.path}:{self.line}"
            where += ": "
        text = f"{where}{self.detail}"
        if self.hint:
            text += f" ({self.hint})"
        return " ".join(text.split())  # always one line


class InputError(RtiacqError):
    """A bad input folder, file or option (missing, unreadable, mismatched)."""


class FormatError(RtiacqError):
    """A file whose content does not follow its format (`.lp`, `.ptm`, JSON, ...)."""


class VersionError(FormatError):
    """A file written by a newer rtiacq (higher major ``format_version``)."""


class CalibrationError(RtiacqError):
    """Calibration cannot go on (no sphere found, every frame saturated, ...)."""


class FitError(RtiacqError):
    """A model cannot be fitted (light set cannot support it, bad data)."""


class ExportError(RtiacqError):
    """A model cannot be written in the asked format."""


class DeviceError(RtiacqError):
    """A device did not answer or answered wrongly; names the device and port."""

    def __init__(self, message: str, *, device: str | None = None, port: str | None = None,
                 hint: str | None = None) -> None:
        self.device = device
        self.port = port
        prefix = " ".join(p for p in (device, f"on {port}" if port else None) if p)
        super().__init__(f"{prefix}: {message}" if prefix else message, hint=hint)


class RtiacqWarning(UserWarning):
    """Soft trouble the user should know about (e.g. lights matched by order)."""
