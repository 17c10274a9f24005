"""What is attached: serial ports, USB still-image (PTP) cameras, simulated devices."""

from __future__ import annotations

from drivers.cameras.ptp import is_still_image
from drivers.domes import DRIVERS


def list_devices() -> dict:
    """``{"serial_ports": [{url, description}], "usb_cameras": [{id, description}],
    "usb_note": str, "simulated": [url]}``."""
    from serial.tools import list_ports
    ports = [{"url": p.device, "description": p.description or ""}
             for p in sorted(list_ports.comports(), key=lambda p: p.device)]
    cams, note = [], ""
    try:
        import usb.core
        for dev in usb.core.find(find_all=True, custom_match=is_still_image):
            cams.append({"id": f"usb:{dev.bus}:{dev.address}",
                         "description": f"{dev.idVendor:04x}:{dev.idProduct:04x}"})
    except Exception as exc:  # noqa: BLE001 - no libusb backend is a normal situation
        note = f"USB not scanned ({type(exc).__name__}: {exc})"
    sims = [f"rtisim://{m}" for m in DRIVERS]
    sims.append("simulated PTP camera (simulators.ptp)")
    return {"serial_ports": ports, "usb_cameras": cams, "usb_note": note or "none found",
            "simulated": sims}

