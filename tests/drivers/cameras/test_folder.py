"""Tethered-folder watcher (DEVICES.md §3d): never hands over a half-written file."""

from __future__ import annotations

import os
import threading
import time

import pytest
from PIL import Image

from drivers.cameras.folder import FolderWatcher, capture_time
from drivers.errors import DeviceTimeout
from rtiacq.core.errors import DeviceError

PIECE = b"x" * 4096


def slow_writer(path, pieces: int, gap_s: float, *, reopen: bool, done: dict) -> None:
    if reopen:
        for _ in range(pieces):
            with open(path, "ab") as fh:
                fh.write(PIECE)
            time.sleep(gap_s)
    else:
        with open(path, "wb") as fh:
            for _ in range(pieces):
                fh.write(PIECE)
                fh.flush()
                time.sleep(gap_s)
    done["t"] = time.monotonic()


@pytest.mark.parametrize("reopen", [False, True])
def test_slow_writer_in_pieces(tmp_path, reopen):
    w = FolderWatcher(tmp_path, poll_s=0.05)
    done: dict = {}
    th = threading.Thread(target=slow_writer,
                          args=(tmp_path / "IMG_0001.JPG", 8, 0.15), kwargs={"reopen": reopen,
                                                                            "done": done})
    th.start()
    try:
        (shot,) = w.wait_for(1, timeout_s=10)
    finally:
        th.join()
    handed = time.monotonic()
    assert shot.paths[0].stat().st_size == 8 * len(PIECE)
    assert handed >= done["t"]  # not before the writer had finished


def test_rename_into_place_is_taken_at_once(tmp_path):
    w = FolderWatcher(tmp_path, poll_s=0.05, stable_s=3.0)
    tmp = tmp_path / ".IMG_0002.JPG.part"
    with open(tmp, "wb") as fh:
        for _ in range(5):
            fh.write(PIECE)
            fh.flush()
            assert w.poll() == []  # temporary names are never handed over
            time.sleep(0.05)
    os.replace(tmp, tmp_path / "IMG_0002.JPG")
    t0 = time.monotonic()
    (shot,) = w.wait_for(1, timeout_s=5)
    assert time.monotonic() - t0 < 2.0  # well below the 3 s stability wait: rename seen
    assert shot.paths[0].name == "IMG_0002.JPG"
    assert shot.paths[0].stat().st_size == 5 * len(PIECE)


def _jpeg(path, stamp: str) -> None:
    img = Image.new("RGB", (8, 8))
    exif = Image.Exif()
    exif.get_ifd(0x8769)[0x9003] = stamp
    img.save(path, exif=exif)


def test_capture_time_order_and_pairs(tmp_path):
    _jpeg(tmp_path / "IMG_9999.JPG", "2026:01:01 10:00:01")
    _jpeg(tmp_path / "IMG_0001.JPG", "2026:01:01 10:00:02")  # the counter wrapped
    (tmp_path / "IMG_9999.CR2").write_bytes(b"raw")
    (tmp_path / "IMG_0001.CR2").write_bytes(b"raw")
    assert capture_time(tmp_path / "IMG_9999.JPG") < capture_time(tmp_path / "IMG_0001.JPG")
    w = FolderWatcher(tmp_path.parent / tmp_path.name, poll_s=0.05, files_per_shot=2)
    w._handed.clear()  # treat the files as new arrivals
    shots = w.wait_for(2, timeout_s=5)
    assert [s.stem for s in shots] == ["IMG_9999", "IMG_0001"]
    assert all(len(s.paths) == 2 for s in shots)


def test_count_checks(tmp_path):
    (tmp_path / "old.jpg").write_bytes(b"before")  # present before watching: ignored
    w = FolderWatcher(tmp_path, poll_s=0.05, stable_s=0.1)
    with pytest.raises(DeviceTimeout, match="0 of 1 files"):
        w.wait_for(1, timeout_s=0.3)
    (tmp_path / "a.jpg").write_bytes(b"1")
    (tmp_path / "b.jpg").write_bytes(b"2")
    with pytest.raises(DeviceError, match="2 files arrived for 1 shot"):
        w.wait_for(1, timeout_s=2)
