"""A simulated PTP camera as a pyusb backend (DEVICES.md §3c, §4).

``usb.core.find(idVendor=..., backend=PtpBackend(camera))`` finds it; the camera serves
frames rendered by the scene renderer under the LED the simulated dome has lit.
"""

from simulators.ptp.backend import PtpBackend
from simulators.ptp.camera import SimulatedCamera

__all__ = ["PtpBackend", "SimulatedCamera"]
