"""PTP containers and datasets as DEVICES.md §3c lays them out (little-endian)."""

from __future__ import annotations

import struct

COMMAND, DATA, RESPONSE, EVENT = 1, 2, 3, 4


def container(kind: int, code: int, tid: int, payload: bytes = b"") -> bytes:
    """12-byte header (length, type, code, transaction id) then the payload."""
    return struct.pack("<IHHI", 12 + len(payload), kind, code, tid) + payload


def params(*values: int) -> bytes:
    return struct.pack(f"<{len(values)}I", *values)


def ptp_string(text: str) -> bytes:
    """u8 count of UCS-2 characters including the NUL, then the characters; "" = 00."""
    if not text:
        return b"\x00"
    data = (text + "\x00").encode("utf-16-le")
    return bytes([len(text) + 1]) + data


def u16_array(values) -> bytes:
    values = list(values)
    return struct.pack(f"<I{len(values)}H", len(values), *values)


def u32_array(values) -> bytes:
    values = list(values)
    return struct.pack(f"<I{len(values)}I", len(values), *values)


def device_info(*, vendor_ext: int, operations, events, props, capture_formats,
                image_formats, manufacturer: str, model: str, version: str,
                serial: str) -> bytes:
    """The DeviceInfo dataset (fields 1–14 of §3c)."""
    return (struct.pack("<HIH", 100, vendor_ext, 100) + ptp_string("") +
            struct.pack("<H", 0) + u16_array(operations) + u16_array(events) +
            u16_array(props) + u16_array(capture_formats) + u16_array(image_formats) +
            ptp_string(manufacturer) + ptp_string(model) + ptp_string(version) +
            ptp_string(serial))


def object_info(*, storage: int, fmt: int, size: int, width: int, height: int, depth: int,
                filename: str, capture_date: str, sequence: int = 0) -> bytes:
    """The ObjectInfo dataset (offsets 0–52, then the strings; Keywords empty)."""
    head = struct.pack("<IHHIHIIIIIIIHII", storage, fmt, 0, size, 0, 0, 0, 0, width, height,
                       depth, 0, 0, 0, sequence)
    assert len(head) == 52
    return (head + ptp_string(filename) + ptp_string(capture_date) +
            ptp_string(capture_date) + b"\x00")
