"""PTP containers and datasets (DEVICES.md §3c): packing and parsing, little-endian."""

from __future__ import annotations

import struct
from dataclasses import dataclass

from rtiacq.core.errors import DeviceError

COMMAND, DATA, RESPONSE, EVENT = 1, 2, 3, 4

RESPONSE_NAMES = {
    0x2001: "OK", 0x2002: "GeneralError", 0x2003: "SessionNotOpen",
    0x2004: "InvalidTransactionID", 0x2005: "OperationNotSupported",
    0x2006: "ParameterNotSupported", 0x2007: "IncompleteTransfer", 0x2008: "InvalidStorageId",
    0x2009: "InvalidObjectHandle", 0x200A: "DevicePropNotSupported",
    0x200B: "InvalidObjectFormatCode", 0x200C: "StoreFull", 0x200D: "ObjectWriteProtected",
    0x200E: "StoreReadOnly", 0x200F: "AccessDenied", 0x2010: "NoThumbnailPresent",
    0x2013: "StoreNotAvailable", 0x2019: "DeviceBusy", 0x201D: "InvalidParameter",
    0x201E: "SessionAlreadyOpen", 0x201F: "TransactionCanceled"}


@dataclass(frozen=True)
class Container:
    """One PTP container: ``kind`` 1–4, ``code``, ``tid``, ``payload`` bytes."""

    kind: int
    code: int
    tid: int
    payload: bytes

    def params(self) -> tuple[int, ...]:
        n = len(self.payload) // 4
        return struct.unpack(f"<{n}I", self.payload[:4 * n])


def pack(kind: int, code: int, tid: int, *params: int, payload: bytes = b"") -> bytes:
    """Container bytes; trailing zero parameters are kept as given."""
    body = struct.pack(f"<{len(params)}I", *params) + payload
    return struct.pack("<IHHI", 12 + len(body), kind, code, tid) + body


def unpack(data: bytes) -> Container:
    if len(data) < 12:
        raise DeviceError(f"PTP container of {len(data)} bytes (< 12)", device="ptp")
    length, kind, code, tid = struct.unpack_from("<IHHI", data)
    if length != len(data):
        raise DeviceError(f"PTP container says {length} bytes, got {len(data)}", device="ptp")
    return Container(kind, code, tid, bytes(data[12:]))


class Reader:
    """Sequential reader of a dataset."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = 0

    def _take(self, fmt: str) -> tuple[int, ...]:
        """Little-endian ``struct`` fields at the cursor; the cursor moves past them."""
        vals = struct.unpack_from("<" + fmt, self.data, self.pos)
        self.pos += struct.calcsize("<" + fmt)
        return vals

    def u8(self) -> int:
        return self._take("B")[0]

    def u16(self) -> int:
        return self._take("H")[0]

    def u32(self) -> int:
        return self._take("I")[0]

    def string(self) -> str:
        if self.pos >= len(self.data):
            return ""
        n = self.u8()
        if n == 0:
            return ""
        raw = self.data[self.pos:self.pos + 2 * n]
        self.pos += 2 * n
        return raw.decode("utf-16-le").rstrip("\x00")

    def u16_array(self) -> tuple[int, ...]:
        """u32 count, then that many u16."""
        return self._take(f"{self.u32()}H")


@dataclass(frozen=True)
class DeviceInfo:
    """The DeviceInfo dataset (GetDeviceInfo 0x1001)."""

    standard_version: int
    vendor_extension_id: int
    operations: tuple[int, ...]
    events: tuple[int, ...]
    properties: tuple[int, ...]
    capture_formats: tuple[int, ...]
    image_formats: tuple[int, ...]
    manufacturer: str
    model: str
    device_version: str
    serial_number: str


def parse_device_info(data: bytes) -> DeviceInfo:
    if len(data) < 12:
        raise DeviceError(f"DeviceInfo of {len(data)} bytes is too short", device="ptp")
    r = Reader(data)
    std, vid, _vver = r.u16(), r.u32(), r.u16()
    r.string()  # VendorExtensionDesc
    r.u16()  # FunctionalMode
    ops, evs, props, cap, img = (r.u16_array() for _ in range(5))
    rest = [r.string() if r.pos < len(data) else "" for _ in range(4)]
    return DeviceInfo(std, vid, ops, evs, props, cap, img, *rest)


@dataclass(frozen=True)
class ObjectInfo:
    """The ObjectInfo dataset (GetObjectInfo 0x1008)."""

    storage_id: int
    object_format: int
    size_bytes: int
    width_px: int
    height_px: int
    bit_depth: int
    parent: int
    sequence: int
    filename: str
    capture_date: str

    @property
    def is_jpeg(self) -> bool:
        """rtiacq rule: JPEG iff ObjectFormat is 0x3801, otherwise RAW."""
        return self.object_format == 0x3801


def parse_object_info(data: bytes) -> ObjectInfo:
    if len(data) < 57:
        raise DeviceError(f"ObjectInfo of {len(data)} bytes is too short", device="ptp")
    storage, fmt, _prot, size = struct.unpack_from("<IHHI", data, 0)
    width, height, depth, parent = struct.unpack_from("<IIII", data, 26)
    (seq,) = struct.unpack_from("<I", data, 48)
    r = Reader(data)
    r.pos = 52
    name = r.string()
    date = r.string()
    return ObjectInfo(storage, fmt, size, width, height, depth, parent, seq, name, date)
