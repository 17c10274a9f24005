"""Tethered capture into a folder (DEVICES.md §3d): hand over only finished files.

A file is finished when (a) it appeared under its final name by a rename from a temporary
name, and no process holds it open for writing; or (b) its size and mtime have not changed
for two polls at least 0.5 s apart and no process holds it open for writing (Linux:
``/proc/*/fd``). Names starting with ``.`` or ``~`` and ``.tmp``/``.part`` files are
ignored. Files come out in capture-time order (EXIF DateTimeOriginal + SubSecTimeOriginal
when present, else mtime), RAW+JPEG pairs sharing a stem count as one shot.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path

from drivers.clock import SYSTEM_CLOCK
from drivers.errors import DeviceTimeout
from rtiacq.core.errors import DeviceError

TEMP_SUFFIXES = (".tmp", ".part")


def is_temporary(name: str) -> bool:
    return name.startswith((".", "~")) or name.lower().endswith(TEMP_SUFFIXES)


@dataclass(frozen=True)
class Shot:
    """One trigger's files (e.g. ``IMG_0001.CR2`` + ``IMG_0001.JPG``), capture time (s)."""

    stem: str
    paths: tuple[Path, ...]
    capture_time: float


class FolderWatcher:
    """Watch ``folder`` for files written by tethering software.

    Parameters
    ----------
    folder : path
    poll_s : float
        Poll interval (the stability rule needs two polls ≥ ``stable_s`` apart).
    stable_s : float
        Minimum time a size/mtime must stay unchanged.
    files_per_shot : int
        Files one trigger produces (2 for RAW+JPEG).
    """

    def __init__(self, folder, *, poll_s: float = 0.1, stable_s: float = 0.5,
                 files_per_shot: int = 1, clock=None) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise DeviceError("watched folder does not exist", device="tethered folder",
                              port=str(self.folder))
        self.poll_s = poll_s
        self.stable_s = stable_s
        self.files_per_shot = files_per_shot
        self.clock = clock or SYSTEM_CLOCK
        self._handed: set[str] = set()
        self._temp_inodes: dict[int, str] = {}
        self._seen: dict[str, tuple[int, int, float]] = {}  # name → (size, mtime_ns, since)
        self._renamed: set[str] = set()
        self._handed.update(p.name for p in self.folder.iterdir())  # what was there before

    def poll(self) -> list[Path]:
        """Files that have become finished since the last call (in no particular order)."""
        now = self.clock.now()
        done = []
        current = {}
        for entry in os.scandir(self.folder):
            if not entry.is_file(follow_symlinks=False):
                continue
            st = entry.stat()
            if is_temporary(entry.name):
                self._temp_inodes[st.st_ino] = entry.name
                continue
            current[entry.name] = st
        for name, st in current.items():
            if name in self._handed:
                continue
            if name not in self._seen and st.st_ino in self._temp_inodes:
                self._renamed.add(name)  # appeared by a rename from a temporary name
            key = (st.st_size, st.st_mtime_ns)
            prev = self._seen.get(name)
            if prev is None or prev[:2] != key:
                self._seen[name] = (*key, now)
                if name not in self._renamed:
                    continue
            path = self.folder / name
            if name not in self._renamed and now - self._seen[name][2] < self.stable_s:
                continue
            if _has_writer(path):
                continue
            done.append(path)
            self._handed.add(name)
            self._seen.pop(name, None)
        return done

    def wait_for(self, n_shots: int, *, timeout_s: float) -> list[Shot]:
        """Wait for ``n_shots`` shots (``files_per_shot`` files each), in capture order.

        Raises :class:`~drivers.errors.DeviceTimeout` with the count found when fewer arrive.
        """
        clock = self.clock
        deadline = clock.now() + timeout_s
        files: list[Path] = []
        want = n_shots * self.files_per_shot
        while True:
            files += self.poll()
            if len(files) >= want or clock.now() >= deadline:
                break
            clock.sleep(self.poll_s)
        shots = _group(files)
        if len(files) < want or len(shots) < n_shots:
            raise DeviceTimeout(f"{len(files)} of {want} files finished within {timeout_s:g} s",
                                device="tethered folder", port=str(self.folder),
                                hint="did the camera fire and the tether software save?")
        if len(files) > want:
            raise DeviceError(f"{len(files)} files arrived for {n_shots} shot(s) of "
                              f"{self.files_per_shot} file(s)", device="tethered folder",
                              port=str(self.folder), hint="set files_per_shot (RAW+JPEG = 2)")
        return shots


def _group(files: list[Path]) -> list[Shot]:
    by_stem: dict[str, list[Path]] = {}
    for p in files:
        by_stem.setdefault(p.stem, []).append(p)
    shots = [Shot(stem, tuple(sorted(ps)), min(capture_time(p) for p in ps))
             for stem, ps in by_stem.items()]
    return sorted(shots, key=lambda s: (s.capture_time, s.stem))


def capture_time(path: Path) -> float:
    """EXIF DateTimeOriginal (+ SubSecTimeOriginal) as POSIX seconds, else the mtime."""
    try:
        import datetime

        from PIL import Image
        with Image.open(path) as im:
            exif = im.getexif().get_ifd(0x8769)
        stamp = exif.get(0x9003)
        if stamp:
            t = datetime.datetime.strptime(stamp.strip("\x00 "), "%Y:%m:%d %H:%M:%S")
            sub = str(exif.get(0x9291, "") or "").strip("\x00 ")
            frac = float(f"0.{sub}") if sub.isdigit() else 0.0
            return t.replace(tzinfo=datetime.UTC).timestamp() + frac
    except Exception:  # noqa: BLE001 - not an image with EXIF: use the file time
        pass
    return path.stat().st_mtime


def _has_writer(path: Path) -> bool:
    """True when some process has ``path`` open for writing (Linux ``/proc``; else False)."""
    if not sys.platform.startswith("linux"):
        return False
    target = os.path.realpath(path)
    try:
        pids = [p for p in os.listdir("/proc") if p.isdigit()]
    except OSError:
        return False
    for pid in pids:
        fd_dir = f"/proc/{pid}/fd"
        try:
            fds = os.listdir(fd_dir)
        except OSError:
            continue
        for fd in fds:
            try:
                if os.readlink(f"{fd_dir}/{fd}") != target:
                    continue
                with open(f"/proc/{pid}/fdinfo/{fd}") as fh:
                    flags = int(fh.readline().split()[1], 8)
            except (OSError, ValueError, IndexError):
                continue
            if flags & (os.O_WRONLY | os.O_RDWR):
                return True
    return False
