"""The simulated PTP camera speaks PTP as DEVICES.md §3c lays it out (raw containers)."""

from __future__ import annotations

import struct

import pytest
import usb.core

from simulators.ptp import PtpBackend, SimulatedCamera
from simulators.ptp.datasets import ptp_string


@pytest.fixture
def dev():
    cam = SimulatedCamera()
    d = usb.core.find(idVendor=0x1209, backend=PtpBackend(cam))
    d.set_configuration()
    d.camera = cam
    return d


def send(d, hexstr: str) -> None:
    d.write(0x01, bytes.fromhex(hexstr.replace(" ", "")))


def read(d) -> bytes:
    return bytes(d.read(0x82, 512))


def test_string_layout():
    assert ptp_string("ab") == bytes.fromhex("03 61 00 62 00 00 00")
    assert ptp_string("") == b"\x00"


def test_descriptors(dev):
    intf = dev.get_active_configuration()[(0, 0)]
    assert intf.bInterfaceClass == 6
    kinds = sorted((e.bEndpointAddress, e.bmAttributes & 3) for e in intf)
    assert kinds == [(0x01, 2), (0x82, 2), (0x83, 3)]


def test_session_rules_and_worked_examples(dev):
    send(dev, "0C000000 0100 0E10 01000000")  # InitiateCapture before OpenSession
    assert read(dev) == bytes.fromhex("0C000000 0300 0320 01000000")  # SessionNotOpen
    send(dev, "10 00 00 00 01 00 02 10 00 00 00 00 01 00 00 00")  # OpenSession(1), tid 0
    assert read(dev) == bytes.fromhex("0C000000 0300 0120 00000000")
    send(dev, "10 00 00 00 01 00 02 10 01 00 00 00 01 00 00 00")
    assert read(dev)[6:8] == struct.pack("<H", 0x201E)  # SessionAlreadyOpen
    send(dev, "14 00 00 00 01 00 0E 10 05 00 00 00 00 00 00 00 00 00 00 00")
    assert read(dev) == bytes.fromhex("0C 00 00 00 03 00 01 20 05 00 00 00")
    ev = bytes(dev.read(0x83, 24))
    assert ev[:8] == bytes.fromhex("10 00 00 00 04 00 02 40") and ev[8:12] == b"\x05\0\0\0"
    handle = struct.unpack_from("<I", ev, 12)[0]
    assert bytes(dev.read(0x83, 24))[6:8] == struct.pack("<H", 0x400D)  # CaptureComplete
    with pytest.raises(usb.core.USBError):
        dev.read(0x83, 24, 10)  # nothing more: times out
    # GetObject on a bad handle: the response comes where the data would have been
    send(dev, "10000000 0100 0910 06000000 EFBEADDE")
    assert read(dev) == bytes.fromhex("0C000000 0300 0920 06000000")
    send(dev, "10000000 0100 0910 07000000" + struct.pack("<I", handle).hex())
    head = read(dev)
    length = struct.unpack_from("<I", head)[0]
    assert head[4:8] == bytes.fromhex("0200 0910")
    data = head
    while len(data) < length:
        data += bytes(dev.read(0x82, 1 << 16))
    assert data[12:14] == b"\xff\xd8"  # a JPEG
    assert read(dev) == bytes.fromhex("0C000000 0300 0120 07000000")


def test_device_info_fields(dev):
    send(dev, "0C000000 0100 0110 00000000")
    data = read(dev)
    assert struct.unpack_from("<HHI", data, 4)[:2] == (2, 0x1001)
    assert len(data) >= 24 and struct.unpack_from("<H", data, 12)[0] == 100
    assert read(dev)[6:8] == b"\x01\x20"
