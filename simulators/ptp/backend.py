"""pyusb backend that plugs a :class:`SimulatedCamera` into ``usb.core`` (DEVICES.md §4).

One device (still-image class 6), one configuration, one interface, three endpoints: bulk
OUT 0x01, bulk IN 0x82, interrupt IN 0x83. Bulk IN returns one container at a time in
packets of at most the buffer size, with a zero-length packet after a container whose
length is a multiple of 512; an empty interrupt endpoint times out (errno 110).
"""

from __future__ import annotations

import errno

import usb.backend
import usb.core

VENDOR_ID, PRODUCT_ID = 0x1209, 0x7274  # pid.codes test VID; our product id
EP_OUT, EP_IN, EP_INT = 0x01, 0x82, 0x83
PACKET = 512


def _fill(buff, data: bytes) -> int:
    """Copy the head of ``data`` that fits into pyusb's ``buff`` (an ``array`` or a
    bytearray); return the byte count."""
    n = min(len(buff), len(data))
    buff[:n] = type(buff)(buff.typecode, data[:n]) if hasattr(buff, "typecode") else data[:n]
    return n


class _Desc:
    def __init__(self, **fields) -> None:
        self.__dict__.update(fields)
        self.extra_descriptors = []


class PtpBackend(usb.backend.IBackend):
    """A pyusb backend serving one simulated PTP camera."""

    def __init__(self, camera) -> None:
        self.camera = camera
        self.config_value = 0
        self.claimed: set[int] = set()
        self._partial = b""  # the rest of the container being sent on bulk IN
        self._zlp_due = False

    def enumerate_devices(self):
        yield self.camera

    def get_parent(self, dev):
        return None

    def get_device_descriptor(self, dev):
        return _Desc(bLength=18, bDescriptorType=1, bcdUSB=0x0200, bDeviceClass=0,
                     bDeviceSubClass=0, bDeviceProtocol=0, bMaxPacketSize0=64,
                     idVendor=VENDOR_ID, idProduct=PRODUCT_ID, bcdDevice=0x0100,
                     iManufacturer=1, iProduct=2, iSerialNumber=3, bNumConfigurations=1,
                     address=7, bus=1, port_number=1, port_numbers=(1,), speed=None)

    def get_configuration_descriptor(self, dev, config):
        if config != 0:
            raise IndexError(config)
        return _Desc(bLength=9, bDescriptorType=2, wTotalLength=39, bNumInterfaces=1,
                     bConfigurationValue=1, iConfiguration=0, bmAttributes=0xC0, bMaxPower=1)

    def get_interface_descriptor(self, dev, intf, alt, config):
        if (intf, alt, config) != (0, 0, 0):
            raise IndexError(intf)
        return _Desc(bLength=9, bDescriptorType=4, bInterfaceNumber=0, bAlternateSetting=0,
                     bNumEndpoints=3, bInterfaceClass=6, bInterfaceSubClass=1,
                     bInterfaceProtocol=1, iInterface=0)

    def get_endpoint_descriptor(self, dev, ep, intf, alt, config):
        table = [(EP_OUT, 0x02, PACKET, 0), (EP_IN, 0x02, PACKET, 0), (EP_INT, 0x03, 24, 8)]
        addr, attrs, size, interval = table[ep]
        return _Desc(bLength=7, bDescriptorType=5, bEndpointAddress=addr, bmAttributes=attrs,
                     wMaxPacketSize=size, bInterval=interval, bRefresh=0, bSynchAddress=0)

    def open_device(self, dev):
        return self

    def close_device(self, dev_handle):
        pass

    def set_configuration(self, dev_handle, config_value):
        self.config_value = config_value

    def get_configuration(self, dev_handle):
        return self.config_value

    def set_interface_altsetting(self, dev_handle, intf, altsetting):
        pass

    def claim_interface(self, dev_handle, intf):
        self.claimed.add(intf)

    def release_interface(self, dev_handle, intf):
        self.claimed.discard(intf)

    def is_kernel_driver_active(self, dev_handle, intf):
        return False

    def detach_kernel_driver(self, dev_handle, intf):
        pass

    def attach_kernel_driver(self, dev_handle, intf):
        pass

    def clear_halt(self, dev_handle, ep):
        pass

    def reset_device(self, dev_handle):
        pass

    def bulk_write(self, dev_handle, ep, intf, data, timeout):
        if ep != EP_OUT:
            raise usb.core.USBError("bad endpoint", errno=errno.EPIPE)
        self.camera.receive(bytes(data))
        return len(data)

    def bulk_read(self, dev_handle, ep, intf, buff, timeout):
        if not self._partial:
            if self._zlp_due:
                self._zlp_due = False
                return 0
            if not self.camera.bulk_in:
                raise usb.core.USBError("Operation timed out", errno=errno.ETIMEDOUT)
            self._partial = self.camera.bulk_in.popleft()
            self._zlp_due = len(self._partial) % PACKET == 0
        n = min(len(buff), len(self._partial))
        n = n - n % PACKET if n > PACKET and n < len(self._partial) else n
        _fill(buff, self._partial[:n])
        self._partial = self._partial[n:]
        return n

    def intr_read(self, dev_handle, ep, intf, buff, timeout):
        if not self.camera.events:
            raise usb.core.USBError("Operation timed out", errno=errno.ETIMEDOUT)
        return _fill(buff, self.camera.events.popleft())

    def ctrl_transfer(self, dev_handle, bmRequestType, bRequest, wValue, wIndex, data, timeout):
        # GET_DESCRIPTOR (string): index 0 = language list, 1–3 maker, product, serial
        if bmRequestType & 0x80 and bRequest == 6 and (wValue >> 8) == 3:
            index = wValue & 0xFF
            if index == 0:
                payload = bytes([4, 3, 0x09, 0x04])
            else:
                text = ["", "rtiacq", "Simulated PTP camera", self.camera.serial][index]
                raw = text.encode("utf-16-le")
                payload = bytes([2 + len(raw), 3]) + raw
            return _fill(data, payload)
        return 0
