"""PTP camera over USB with pyusb (DEVICES.md §3c): session, capture, download.

Standard path: OpenSession → InitiateCapture → ObjectAdded / CaptureComplete events on the
interrupt endpoint → GetObjectInfo → GetObject → DeleteObject. Canon EOS (VendorExtensionID
0x0B): SetRemoteMode, SetEventMode, GetEvent polling, RemoteRelease (or RemoteReleaseOn/Off),
EOS GetObject, TransferComplete. Nikon (0x0A): InitiateCaptureRecInSdram, DeviceReady,
GetEvent, then the standard GetObjectInfo/GetObject.
"""

from __future__ import annotations

import errno
import struct
import time
from dataclasses import dataclass

from drivers.cameras import ptp_codec as pc
from drivers.clock import SYSTEM_CLOCK
from rtiacq.core.errors import DeviceError

OK, DEVICE_BUSY = 0x2001, 0x2019
EV_OBJECT_ADDED, EV_CAPTURE_COMPLETE, EV_STORE_FULL = 0x4002, 0x400D, 0x400A
VENDOR_NIKON, VENDOR_CANON = 0x0A, 0x0B


@dataclass(frozen=True)
class CapturedFile:
    """One downloaded file: ``info`` (ObjectInfo) and its bytes."""

    info: pc.ObjectInfo
    data: bytes

    @property
    def filename(self) -> str:
        return self.info.filename


class PtpError(DeviceError):
    """A PTP operation answered with an error response code."""

    def __init__(self, message: str, *, code: int, port: str | None = None) -> None:
        self.code = code
        super().__init__(message, device="ptp camera", port=port)


class PtpCamera:
    """A still-image-class USB device spoken to over PTP.

    Parameters
    ----------
    device : usb.core.Device
        From ``usb.core.find`` (any backend, e.g. the simulated camera's).
    timeout_ms : int
        Per-transfer timeout.
    """

    def __init__(self, device, *, timeout_ms: int = 5000, clock=None) -> None:
        self.dev = device
        self.timeout_ms = timeout_ms
        self.clock = clock or SYSTEM_CLOCK
        self.tid = 0
        self.info: pc.DeviceInfo | None = None
        self.port = f"usb:{getattr(device, 'bus', '?')}:{getattr(device, 'address', '?')}"
        self._ep_out = self._ep_in = self._ep_int = None

    @classmethod
    def find(cls, *, backend=None, **kw) -> PtpCamera:
        """The first still-image-class device pyusb finds (with ``backend`` when given)."""
        import usb.core
        try:
            dev = usb.core.find(backend=backend, custom_match=is_still_image)
        except usb.core.NoBackendError as exc:
            raise DeviceError("no USB backend (libusb) available", device="ptp camera",
                              hint="install libusb, or pass a backend") from exc
        if dev is None:
            raise DeviceError("no PTP camera found on USB", device="ptp camera",
                              hint="is it connected, switched on and in PTP mode?")
        return cls(dev, **kw)

    # ------------------------------------------------------------ transport
    def open(self) -> pc.DeviceInfo:
        """Configure, claim the interface, GetDeviceInfo and OpenSession."""
        import usb.core
        import usb.util
        d = self.dev
        try:
            d.set_configuration()
            intf = next(i for i in d.get_active_configuration() if i.bInterfaceClass == 6)
            if d.is_kernel_driver_active(intf.bInterfaceNumber):
                d.detach_kernel_driver(intf.bInterfaceNumber)
            usb.util.claim_interface(d, intf.bInterfaceNumber)
        except (usb.core.USBError, StopIteration) as exc:
            raise DeviceError(f"cannot claim the camera's PTP interface ({exc})",
                              device="ptp camera", port=self.port) from None
        for ep in intf:
            kind = usb.util.endpoint_type(ep.bmAttributes)
            inward = usb.util.endpoint_direction(ep.bEndpointAddress) == usb.util.ENDPOINT_IN
            if kind == usb.util.ENDPOINT_TYPE_BULK:
                if inward:
                    self._ep_in = ep.bEndpointAddress
                else:
                    self._ep_out = ep.bEndpointAddress
            elif kind == usb.util.ENDPOINT_TYPE_INTR and inward:
                self._ep_int = ep.bEndpointAddress
        if None in (self._ep_in, self._ep_out, self._ep_int):
            raise DeviceError("PTP interface lacks bulk IN/OUT or interrupt IN",
                              device="ptp camera", port=self.port)
        self.info = pc.parse_device_info(self.transaction(0x1001, session_free=True)[1])
        self.tid = 0
        self.transaction(0x1002, 1, session_free=True)  # OpenSession, transaction id 0
        return self.info

    def close(self) -> None:
        try:
            self.transaction(0x1003)
        finally:
            import usb.util
            usb.util.dispose_resources(self.dev)

    def _write(self, data: bytes) -> None:
        import usb.core
        try:
            self.dev.write(self._ep_out, data, self.timeout_ms)
        except usb.core.USBError as exc:
            raise DeviceError(f"USB write failed ({exc})", device="ptp camera",
                              port=self.port) from None

    def _read_container(self) -> pc.Container:
        """One container from bulk IN, over as many packets as it needs."""
        import usb.core
        try:
            first = bytes(self.dev.read(self._ep_in, 512, self.timeout_ms))
            while not first:  # a stray zero-length packet
                first = bytes(self.dev.read(self._ep_in, 512, self.timeout_ms))
            (length,) = struct.unpack_from("<I", first)
            buf = bytearray(first)
            while len(buf) < length:
                chunk = self.dev.read(self._ep_in, min(1 << 20, length - len(buf) + 512),
                                      self.timeout_ms)
                if len(chunk) == 0:
                    break
                buf += bytes(chunk)
            if length % 512 == 0:  # the end of the data phase is a zero-length packet
                try:
                    self.dev.read(self._ep_in, 512, 50)
                except usb.core.USBError:
                    pass
        except usb.core.USBError as exc:
            raise DeviceError(f"no PTP reply ({exc})", device="ptp camera",
                              port=self.port) from None
        return pc.unpack(bytes(buf))

    def transaction(self, op: int, *params: int, session_free: bool = False,
                    check: bool = True) -> tuple[pc.Container, bytes]:
        """Command phase, optional data-in phase, response phase.

        Returns the response container and the data (b"" when none).
        """
        tid = self.tid if (op == 0x1002 or session_free) else self._next_tid()
        self._write(pc.pack(pc.COMMAND, op, tid, *params))
        data = b""
        c = self._read_container()
        if c.kind == pc.DATA:
            data = c.payload
            c = self._read_container()
        if c.kind != pc.RESPONSE:
            raise DeviceError(f"expected a PTP response to 0x{op:04X}, got container type "
                              f"{c.kind}", device="ptp camera", port=self.port)
        if c.tid != tid:
            raise DeviceError(f"PTP response for transaction {c.tid}, expected {tid}",
                              device="ptp camera", port=self.port)
        if check and c.code != OK:
            name = pc.RESPONSE_NAMES.get(c.code, f"0x{c.code:04X}")
            raise PtpError(f"operation 0x{op:04X} answered {name} (0x{c.code:04X})",
                           code=c.code, port=self.port)
        return c, data

    def _next_tid(self) -> int:
        self.tid += 1
        return self.tid

    def wait_event(self, codes: set[int], timeout_s: float) -> pc.Container:
        """The next event whose code is in ``codes`` (others skipped), from interrupt IN."""
        import usb.core
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                raw = bytes(self.dev.read(self._ep_int, 64, 100))
            except usb.core.USBError as exc:
                if getattr(exc, "errno", None) in (errno.ETIMEDOUT, 16, None):
                    continue
                raise DeviceError(f"event endpoint failed ({exc})", device="ptp camera",
                                  port=self.port) from None
            ev = pc.unpack(raw)
            if ev.code == EV_STORE_FULL:
                raise PtpError("camera card is full (StoreFull event)", code=0x400A,
                               port=self.port)
            if ev.code in codes:
                return ev
        raise DeviceError(f"no camera event {sorted(hex(c) for c in codes)} within "
                          f"{timeout_s:g} s", device="ptp camera", port=self.port,
                          hint="did the camera fire?")

    # ------------------------------------------------------------ capture
    def supports(self, op: int) -> bool:
        return self.info is not None and op in self.info.operations

    def capture(self, *, timeout_s: float = 10.0, delete: bool = True) -> list[CapturedFile]:
        """Fire, wait for the new object(s), download them (and delete from the card)."""
        vid = self.info.vendor_extension_id if self.info else 0
        if vid == VENDOR_CANON and self.supports(0x9116):
            return self._capture_canon(timeout_s=timeout_s, delete=delete)
        if vid == VENDOR_NIKON and self.supports(0x90C0):
            return self._capture_nikon(timeout_s=timeout_s, delete=delete)
        return self._capture_standard(timeout_s=timeout_s, delete=delete)

    def _download(self, handle: int, *, delete: bool, eos: bool = False) -> CapturedFile:
        info = pc.parse_object_info(self.transaction(0x1008, handle)[1])
        _, data = self.transaction(0x9104 if eos else 0x1009, handle)
        if len(data) != info.size_bytes:
            raise DeviceError(f"downloaded {len(data)} bytes of {info.filename}, ObjectInfo "
                              f"says {info.size_bytes}", device="ptp camera", port=self.port)
        if eos:
            self.transaction(0x9117, handle)  # EOS TransferComplete
        if delete:
            self.transaction(0x9105 if eos else 0x100B, handle)
        return CapturedFile(info, data)

    def _capture_standard(self, *, timeout_s: float, delete: bool) -> list[CapturedFile]:
        self.transaction(0x100E, 0, 0)
        handles = []
        while True:
            ev = self.wait_event({EV_OBJECT_ADDED, EV_CAPTURE_COMPLETE}, timeout_s)
            if ev.code == EV_OBJECT_ADDED:
                handles.append(ev.params()[0])
            elif handles:
                break
        return [self._download(h, delete=delete) for h in handles]

    def _capture_canon(self, *, timeout_s: float, delete: bool) -> list[CapturedFile]:
        self.transaction(0x9114, 1)  # SetRemoteMode
        self.transaction(0x9115, 1)  # SetEventMode
        self._eos_events()  # drain the initial state
        if self.supports(0x910F):
            self.transaction(0x910F)
        else:
            self.transaction(0x9128, 1, 0)
            self.transaction(0x9128, 2, 0)
            self.transaction(0x9129, 2)
            self.transaction(0x9129, 1)
        deadline = time.monotonic() + timeout_s
        handles: list[int] = []
        while not handles and time.monotonic() < deadline:
            handles = [h for code, h in self._eos_events() if code in (0xC181, 0xC186)]
        if not handles:
            raise DeviceError("no ObjectAddedEx from the Canon within the timeout",
                              device="ptp camera", port=self.port)
        return [self._download(h, delete=delete, eos=True) for h in handles]

    def _eos_events(self) -> list[tuple[int, int]]:
        data = self.transaction(0x9116)[1]
        out, pos = [], 0
        while pos + 8 <= len(data):
            size, code = struct.unpack_from("<II", data, pos)
            if size < 8 or code == 0:
                break
            handle = struct.unpack_from("<I", data, pos + 8)[0] if size >= 12 else 0
            out.append((code, handle))
            pos += size
        return out

    def _capture_nikon(self, *, timeout_s: float, delete: bool) -> list[CapturedFile]:
        self.transaction(0x90C0, 0xFFFFFFFF)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            c, _ = self.transaction(0x90C8, check=False)
            if c.code != DEVICE_BUSY:
                break
            self.clock.sleep(0.05)
        data = self.transaction(0x90C7)[1]
        (n,) = struct.unpack_from("<H", data)
        events = [struct.unpack_from("<HI", data, 2 + 6 * k) for k in range(n)]
        handles = [h for code, h in events if code == EV_OBJECT_ADDED]
        if not handles:
            raise DeviceError("the Nikon reported no new object", device="ptp camera",
                              port=self.port)
        return [self._download(h, delete=delete) for h in handles]


def is_still_image(dev) -> bool:
    """True when a pyusb device has a still-image-class (6, PTP) interface."""
    try:
        return any(i.bInterfaceClass == 6 for cfg in dev for i in cfg)
    except Exception:  # noqa: BLE001
        return False


__all__ = ["CapturedFile", "PtpCamera", "PtpError", "is_still_image"]
