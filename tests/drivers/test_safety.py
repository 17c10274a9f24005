"""All-off safety across processes: SIGTERM and SIGINT to a process holding a lit dome
switch it off (the dome simulator runs in its own process and reports its LEDs)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

CHILD = """
import sys, time
from drivers.domes import driver_class
d = driver_class("rtiacq")(sys.argv[1])
d.connect()
d.led_on(33)
print("lit", flush=True)
time.sleep(30)
"""


@pytest.fixture
def server():
    proc = subprocess.Popen([sys.executable, "-u", "-m", "simulators.dome", "rtiacq", "--tcp",
                             "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        yield proc, proc.stdout.readline().strip()
    finally:
        proc.kill()
        proc.wait(timeout=10)
        proc.stdout.close()
        proc.stderr.close()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_switches_all_off(server, sig):
    proc, url = server
    child = subprocess.Popen([sys.executable, "-c", CHILD, url], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "lit", child.stderr.read()
        child.send_signal(sig)
        child.wait(timeout=10)
    finally:
        child.kill()
        child.wait(timeout=10)
        child.stdout.close()
        child.stderr.close()
    time.sleep(0.3)
    proc.kill()
    states = [ln.split()[2] for ln in proc.stdout.read().splitlines() if ln.startswith("lit ")]
    assert "33" in states and states[-1] == "-"
