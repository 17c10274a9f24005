"""PTP driver: capture and download a frame from the simulated camera (DEVICES.md §3c, §4),
the frame lit by the LED a simulated dome has on (and a dead LED gives a dark frame)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import simulators  # noqa: F401
from drivers.cameras.ptp import PtpCamera, PtpError
from drivers.domes import driver_class
from simulators.ptp import PtpBackend, SimulatedCamera
from simulators.scene import SceneConfig, build_scene, render_frame


@pytest.fixture(scope="module")
def scene():
    from importlib import resources
    with resources.as_file(resources.files("rtiacq.core") / "domes" / "nab.json") as p:
        return build_scene(SceneConfig(size_px=(96, 64), lights=str(p), spheres=1,
                                       sphere_diameter_px=16, noise=False))


def decode(data: bytes) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)[..., ::-1]
    return img.astype(np.float64) / 255.0


def psnr(a, b) -> float:
    return float(10 * np.log10(1.0 / max(np.mean((a - b) ** 2), 1e-12)))


@pytest.mark.parametrize("vendor", [None, "canon", "nikon"])
def test_capture_downloads_the_lit_frame(scene, vendor):
    from rtiacq.core.colour import linear_to_srgb
    dome = driver_class("nab")("rtisim://nab?time_scale=0")
    dome.connect()
    cam_sim = SimulatedCamera(scene=scene, vendor=vendor, raw=True)
    cam = PtpCamera.find(backend=PtpBackend(cam_sim))
    info = cam.open()
    assert info.serial_number == "SIM0001"
    try:
        dome.led_on(12)
        files = cam.capture()
    finally:
        dome.close()
        cam.close()
    assert [f.filename for f in files] == ["IMG_0001.JPG", "IMG_0001.RAW"]
    jpg, raw = files
    assert jpg.info.is_jpeg and not raw.info.is_jpeg
    assert cam_sim.objects == {}  # deleted from the card after download
    truth = np.clip(linear_to_srgb(np.clip(render_frame(scene, 12), 0, 1)), 0, 1)
    assert psnr(decode(jpg.data), truth) > 35.0
    other = np.clip(linear_to_srgb(np.clip(render_frame(scene, 40), 0, 1)), 0, 1)
    assert psnr(decode(jpg.data), other) < psnr(decode(jpg.data), truth) - 3.0


def test_dead_led_gives_a_dark_frame(scene):
    dome = driver_class("nab")("rtisim://nab?time_scale=0&dead_led=7")
    dome.connect()
    cam = PtpCamera.find(backend=PtpBackend(SimulatedCamera(scene=scene)))
    cam.open()
    dome.led_on(7)  # the Nab cannot know; the frame shows it
    (jpg,) = cam.capture()
    dome.close()
    assert decode(jpg.data).max() < 0.02


def test_store_full_is_a_typed_error(scene):
    cam = PtpCamera.find(backend=PtpBackend(SimulatedCamera(scene=scene, capacity=1)))
    cam.open()
    cam.capture(delete=False)
    with pytest.raises(PtpError, match="StoreFull"):
        cam.capture()


def test_no_camera_found():
    from rtiacq.core.errors import DeviceError

    class Empty(PtpBackend):
        def enumerate_devices(self):
            return iter(())
    with pytest.raises(DeviceError, match="no PTP camera"):
        PtpCamera.find(backend=Empty(None))
