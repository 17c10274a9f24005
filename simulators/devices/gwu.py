"""Simulated GWU three-band dome, repo ``nichlock/rti`` (DEVICES.md §1.2), 115200 baud.

Single-key commands, each byte echoed on its own line, ``>`` prompt after every command.
LED objects 0–63 = channel 1 (UV), 64–127 = channel 2 (white), 128–191 = channel 3 (IR);
the rtiacq index is the object number.
"""

from __future__ import annotations

from simulators.devices.engine import Delay, Read

BAUD = 115200
N_LEDS = 192
NAMES = ("Ultra Vt", "White", "InfraRed")
BOOT = ["Serial initialized from EEPROM",
        "Reflectance Transformation Imager Serial Interface v1.0",
        "DISABLE LINE ENDINGS",
        "Beiginning display via RA8875...",
        "Initialized Display.",
        "Setting channel color names:", *NAMES, "", "For help, press 'h'"]
HELP = ["Commands:", "0: next LED", ".: previous LED", "x: all LEDs off", "1/2/3: column scan",
        "r: ring scan", "c: column scan", "m: free RAM", "s: restart", "a: settings",
        "e: EEPROM reset", "t: touch calibration", "h: help"]  # wording of the list: ours
NOTHING = ["Did nothing; that key is not assigned to a command.", "", "Enter 'h' for help."]


class GwuFirmware:
    """§1.2 sketch; state for tests: ``counter`` (0…192)."""

    def __init__(self, io) -> None:
        self.io = io
        self.counter = 0

    def _say(self, text: str) -> None:
        self.io.send(text + "\r\n")

    def _prompt(self) -> None:
        self.io.send(">")

    def _light(self, obj: int | None) -> None:
        self.io.set_lit(() if obj is None or not 0 <= obj < N_LEDS else (obj,))

    def _show(self, n: int) -> None:
        """Light LED object ``n`` and report it, as the ``0`` and ``.`` keys do."""
        self._light(n)
        self._say(f"LED number: {n}; on pin {n % 8 + 1}")

    def run(self):
        for line in BOOT:
            self._say(line)
        self._prompt()
        while True:
            b = yield Read()
            self._say(chr(b) if b != 0x0A else "")
            self.io.command()
            yield from self._key(b)
            self._prompt()

    def _wait_key(self):
        b = yield Read()
        self._say(chr(b))
        return b

    def _key(self, b: int):
        k = chr(b)
        if b == 0x0A:
            self._say("!Please disable newlines!")
        elif k == "0":
            if self.counter < N_LEDS:
                self._show(self.counter)
                self.counter += 1
        elif k == ".":
            if self.counter > 1:
                self.counter -= 1
                self._show(self.counter - 1)
        elif k == "x":
            self._light(None)
            self.counter = 0
            self._say("All LEDs shut off, active LED number reset to zero.")
        elif k == "m":
            self._say("RAM bytes remaining: 5234")
        elif k == "h":
            for line in HELP:
                self._say(line)
        elif k in "123":
            ch = int(k) - 1
            self._say(f"Column scanning on channel {k}: {NAMES[ch]}")
            for col in range(8):
                self.io.set_lit(ch * 64 + r * 8 + col for r in range(8))
                yield Delay(0.1)
            self._light(None)
        elif k in "rc":
            what = "Ring" if k == "r" else "Col"
            self._say(f"{what} scan called, enter {what.lower()} number... (c to cancel.)")
            n = yield from self._wait_key()
            self._say("Enter channel... (c to cancel.)")
            ch = yield from self._wait_key()
            if chr(n).isdigit() and chr(ch) in "123":
                base, i = (int(chr(ch)) - 1) * 64, int(chr(n)) % 8
                leds = ([base + i * 8 + c for c in range(8)] if k == "c"
                        else [base + r * 8 + i for r in range(8)])  # the firmware swaps them
                self.io.set_lit(leds)
                yield Delay(0.5)
                self._light(None)
        elif k == "s":
            self._say("Restarting... (c to cancel.)")
            b2 = yield Read(4.0)
            if b2 == ord("c"):
                self._say("c")
                self._say("Cancelled.")
            else:
                self._say("Restarted.")
                self._light(None)
                self.counter = 0
                for line in BOOT:
                    self._say(line)
        elif k == "a":
            self._say("Settings: 1 reset, 2 baud, 3 channel names, 4 verbose, 5 default "
                      "channel (c to cancel.)")
            while (yield from self._wait_key()) != ord("c"):
                pass
            self._say("Cancelled.")
        elif k == "e":
            self._say("EEPROM reset: r partial, c full (Y/N)")
            yield from self._wait_key()
            ans = yield from self._wait_key()
            self._say("Clearing. T- Done." if chr(ans) in "Yy" else "Cancelled.")
        elif k == "t":
            self._say("Touch screen calibration...")
            self._say("Done.")
        else:
            for line in NOTHING:
                self._say(line)


def factory(io) -> GwuFirmware:
    return GwuFirmware(io)
