"""The simulated camera's PTP responder: operations, responses, events (DEVICES.md §3c).

Standard capture (InitiateCapture → ObjectAdded + CaptureComplete events → GetObjectInfo →
GetObject → DeleteObject), the Canon EOS path (SetRemoteMode, SetEventMode, GetEvent,
RemoteRelease / RemoteReleaseOn/Off, EOS GetObject, TransferComplete) and the Nikon path
(InitiateCaptureRecInSdram, DeviceReady, GetEvent). Frames come from the scene renderer
under the LED that the simulated dome has lit (a dark frame when none is).
"""

from __future__ import annotations

import struct
import time
from collections import deque

import numpy as np

from simulators.devices.lightbus import BUS
from simulators.ptp import datasets as ds

OK, GENERAL_ERROR, SESSION_NOT_OPEN, INVALID_TID = 0x2001, 0x2002, 0x2003, 0x2004
NOT_SUPPORTED, INVALID_HANDLE, SESSION_ALREADY_OPEN = 0x2005, 0x2009, 0x201E
DEVICE_BUSY, STORE_FULL = 0x2019, 0x200C
EV_OBJECT_ADDED, EV_CAPTURE_COMPLETE = 0x4002, 0x400D
STORAGE = 0x00010001
JPEG, RAW = 0x3801, 0x3000

STANDARD_OPS = [0x1001, 0x1002, 0x1003, 0x1004, 0x1007, 0x1008, 0x1009, 0x100B, 0x100E,
                0x1015]
CANON_OPS = [0x9114, 0x9115, 0x9116, 0x910F, 0x9128, 0x9129, 0x9104, 0x9117, 0x9105]
NIKON_OPS = [0x90C0, 0x90C8, 0x90C7]
VENDORS = {None: (0x0000, "rtiacq"), "canon": (0x000B, "Canon Inc."),
           "nikon": (0x000A, "Nikon Corporation")}


class SimulatedCamera:
    """A PTP camera. ``vendor``: None (standard only), ``"canon"`` or ``"nikon"``.

    Parameters
    ----------
    scene : simulators.scene.Scene, optional
        Renders frame i under LED i; when None a small scene over the ``dome`` model's
        nominal geometry is built on first capture.
    dome : str
        Built-in dome model whose LED numbering the frames follow.
    raw : bool
        Store a RAW (format 0x3000, 16-bit linear, same stem) beside each JPEG.
    capacity : int
        Objects the card holds before StoreFull.
    """

    def __init__(self, *, scene=None, dome: str = "rtiacq", vendor: str | None = None,
                 raw: bool = False, size_px: tuple[int, int] = (96, 64), capacity: int = 999,
                 bus=None, serial: str = "SIM0001") -> None:
        if vendor not in VENDORS:
            raise ValueError(f"vendor must be one of {list(VENDORS)}")
        self.scene = scene
        self.dome = dome
        self.vendor = vendor
        self.raw = raw
        self.size_px = size_px
        self.capacity = capacity
        self.bus = BUS if bus is None else bus
        self.serial = serial
        self.session: int | None = None
        self.last_tid = -1
        self.objects: dict[int, tuple[bytes, bytes]] = {}  # handle → (ObjectInfo, data)
        self.next_handle = 0x00010001
        self.counter = 0
        self.bulk_in: deque[bytes] = deque()  # whole containers, served in packets
        self.events: deque[bytes] = deque()
        self.eos_events: list[tuple[int, int]] = []  # (event code, handle)
        self.nikon_events: list[tuple[int, int]] = []
        self.busy_polls = 0
        self.log: list[tuple[str, int]] = []  # (phase, code) for tests
        self.shots: list[tuple[frozenset[int], str]] = []  # (lit LEDs, file name)
        self._pending: tuple[int, int, tuple[int, ...]] | None = None
        self._inbuf = b""

    # ------------------------------------------------------------- transport
    def receive(self, data: bytes) -> None:
        """Bytes the host wrote to the bulk OUT endpoint."""
        self._inbuf += bytes(data)
        while len(self._inbuf) >= 12:
            length, kind, code, tid = struct.unpack_from("<IHHI", self._inbuf)
            if len(self._inbuf) < length:
                return
            body, self._inbuf = self._inbuf[12:length], self._inbuf[length:]
            if kind == ds.COMMAND:
                self.log.append(("command", code))
                n = len(body) // 4
                self._command(code, tid, struct.unpack(f"<{n}I", body[:4 * n]))
            elif kind == ds.DATA:
                self.log.append(("data-out", code))
                self._respond(code, tid, OK)

    def _respond(self, code: int, tid: int, rc: int, *values: int) -> None:
        self.log.append(("response", rc))
        self.bulk_in.append(ds.container(ds.RESPONSE, rc, tid, ds.params(*values)))

    def _data(self, code: int, tid: int, payload: bytes) -> None:
        self.log.append(("data-in", code))
        self.bulk_in.append(ds.container(ds.DATA, code, tid, payload))

    def _event(self, code: int, tid: int, *values: int) -> None:
        self.events.append(ds.container(ds.EVENT, code, tid, ds.params(*values)))

    # ------------------------------------------------------------- operations
    def _operations(self) -> list[int]:
        return STANDARD_OPS + (CANON_OPS if self.vendor == "canon" else []) + \
            (NIKON_OPS if self.vendor == "nikon" else [])

    def _command(self, op: int, tid: int, p: tuple[int, ...]) -> None:
        if op == 0x1001:
            vid, maker = VENDORS[self.vendor]
            self._data(op, tid, ds.device_info(
                vendor_ext=vid, operations=self._operations(),
                events=[EV_OBJECT_ADDED, EV_CAPTURE_COMPLETE, 0x400A],
                props=[0x5001], capture_formats=[JPEG], image_formats=[JPEG, RAW],
                manufacturer=maker, model="rtiacq simulated camera", version="1.0",
                serial=self.serial))
            return self._respond(op, tid, OK)
        if op == 0x1002:
            if self.session is not None:
                return self._respond(op, tid, SESSION_ALREADY_OPEN)
            self.session, self.last_tid = (p[0] if p else 1), tid
            return self._respond(op, tid, OK)
        if self.session is None:
            return self._respond(op, tid, SESSION_NOT_OPEN)
        if tid <= self.last_tid:
            return self._respond(op, tid, INVALID_TID)
        self.last_tid = tid
        if op not in self._operations():
            return self._respond(op, tid, NOT_SUPPORTED)
        handler = getattr(self, f"_op_{op:04x}", None)
        if handler is None:
            return self._respond(op, tid, OK)
        handler(op, tid, p)

    def _op_1003(self, op, tid, p):
        self.session = None
        self._respond(op, tid, OK)

    def _op_1004(self, op, tid, p):
        self._data(op, tid, ds.u32_array([STORAGE]))
        self._respond(op, tid, OK)

    def _op_1007(self, op, tid, p):
        self._data(op, tid, ds.u32_array(sorted(self.objects)))
        self._respond(op, tid, OK)

    def _op_1008(self, op, tid, p):
        if not p or p[0] not in self.objects:
            return self._respond(op, tid, INVALID_HANDLE)  # response instead of data
        self._data(op, tid, self.objects[p[0]][0])
        self._respond(op, tid, OK)

    def _op_1009(self, op, tid, p):
        if not p or p[0] not in self.objects:
            return self._respond(op, tid, INVALID_HANDLE)
        self._data(op, tid, self.objects[p[0]][1])
        self._respond(op, tid, OK)

    _op_9104 = _op_1009  # EOS GetObject

    def _op_100b(self, op, tid, p):
        if not p or p[0] not in self.objects:
            return self._respond(op, tid, INVALID_HANDLE)
        del self.objects[p[0]]
        self._respond(op, tid, OK)

    _op_9105 = _op_100b  # EOS DeleteObject

    def _op_1015(self, op, tid, p):
        self._data(op, tid, b"\x64")  # BatteryLevel 100
        self._respond(op, tid, OK)

    def _op_100e(self, op, tid, p):
        handles = self._capture()
        if handles is None:
            self._respond(op, tid, STORE_FULL)
            return self._event(0x400A, tid)
        self._respond(op, tid, OK)
        for h in handles:
            self._event(EV_OBJECT_ADDED, tid, h)  # tid copied (drivers must not rely on it)
        self._event(EV_CAPTURE_COMPLETE, tid)

    # Canon EOS
    def _op_910f(self, op, tid, p):
        self._eos_release()
        self._respond(op, tid, OK, 0)

    def _op_9128(self, op, tid, p):
        if p and p[0] == 2:
            self._eos_release()
        self._respond(op, tid, OK)

    def _eos_release(self) -> None:
        handles = self._capture() or []
        self.eos_events += [(0xC181, h) for h in handles]

    def _op_9116(self, op, tid, p):
        """EOS GetEvent: records (u32 size, u32 type, payload), ended by (8, 0). The
        ObjectAddedEx payload starts with u32 handle, u32 storage (our layout)."""
        out = b""
        for code, h in self.eos_events:
            info = self.objects[h][0]
            payload = struct.pack("<II", h, STORAGE) + info[4:6] + b"\x00\x00"
            out += struct.pack("<II", 8 + len(payload), code) + payload
        self.eos_events.clear()
        self._data(op, tid, out + struct.pack("<II", 8, 0))
        self._respond(op, tid, OK)

    # Nikon
    def _op_90c0(self, op, tid, p):
        handles = self._capture() or []
        self.nikon_events += [(EV_OBJECT_ADDED, h) for h in handles]
        self.busy_polls = 2
        self._respond(op, tid, OK)

    def _op_90c8(self, op, tid, p):
        if self.busy_polls > 0:
            self.busy_polls -= 1
            return self._respond(op, tid, DEVICE_BUSY)
        self._respond(op, tid, OK)

    def _op_90c7(self, op, tid, p):
        """Nikon GetEvent: u16 count, then (u16 code, u32 param) each (our layout)."""
        out = struct.pack("<H", len(self.nikon_events))
        for code, h in self.nikon_events:
            out += struct.pack("<HI", code, h)
        self.nikon_events.clear()
        self._data(op, tid, out)
        self._respond(op, tid, OK)

    # ------------------------------------------------------------- capture
    def _render(self, lit: frozenset[int]) -> np.ndarray:
        if self.scene is None:
            from importlib import resources

            from simulators.scene import SceneConfig, build_scene
            path = resources.files("rtiacq.core").joinpath("domes", f"{self.dome}.json")
            with resources.as_file(path) as p:
                self.scene = build_scene(SceneConfig(size_px=self.size_px, lights=str(p),
                                                     spheres=1, sphere_diameter_px=16,
                                                     noise=False))
        from simulators.scene import render_frame
        w, h = self.scene.config.size_px
        img = np.zeros((h, w, 3), np.float32)
        for i in lit:
            if 0 <= i < self.scene.n_frames:
                img += render_frame(self.scene, i)
        return img

    def _capture(self) -> list[int] | None:
        if len(self.objects) >= self.capacity:
            return None
        import cv2

        from rtiacq.core.colour import linear_to_srgb
        lit = self.bus.lit()
        img = np.clip(self._render(lit), 0.0, 1.0)
        self.counter += 1
        stem = f"IMG_{self.counter:04d}"
        srgb = (linear_to_srgb(img) * 255.0 + 0.5).astype(np.uint8)
        ok, jpg = cv2.imencode(".jpg", srgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
        stamp = time.strftime("%Y%m%dT%H%M%S")
        h, w = img.shape[:2]
        files = [(f"{stem}.JPG", JPEG, jpg.tobytes(), 8)]
        if self.raw:
            raw = struct.pack("<II", w, h) + (img * 65535.0 + 0.5).astype("<u2").tobytes()
            files.append((f"{stem}.RAW", RAW, raw, 16))
        handles = []
        for name, fmt, data, depth in files:
            info = ds.object_info(storage=STORAGE, fmt=fmt, size=len(data), width=w, height=h,
                                  depth=depth, filename=name, capture_date=stamp,
                                  sequence=self.counter)
            self.objects[self.next_handle] = (info, data)
            handles.append(self.next_handle)
            self.next_handle += 1
        self.shots.append((lit, f"{stem}.JPG"))
        return handles
