"""Simulated controller speaking the rtiacq reference protocol (DEVICES.md §2, v1).

Tags, checksums, one reply per request, ``#`` boot line, watchdog and max-on in virtual
time, ``ERR 9`` for LEDs listed in ``dead_led`` (a build with current sensing).
"""

from __future__ import annotations

from simulators.devices.engine import Delay, Read

BAUD = 115200
LEDS = 64
BANDS = ("WHITE", "UV365", "IR940")
FW = "1.0.0"
MAX_LINE = 128
INF = float("inf")


def checksum(text: bytes) -> int:
    """XOR of every byte (§2 line grammar)."""
    x = 0
    for b in text:
        x ^= b
    return x


class RtiacqFirmware:
    """§2 firmware; state exposed for tests: ``band``, ``led``, ``level``, ``wdt_s``."""

    OWN_WATCHDOG = True

    def __init__(self, io) -> None:
        self.io = io
        self.band = 0
        self.led = 0
        self.level = 0
        self.wdt_s = (io.knobs.watchdog_ms / 1000.0) or 10.0
        self.maxon_s = 30.0
        self.tripped = 0
        self.temp = 31
        self._last_valid = 0.0
        self._lit_since = INF

    # ------------------------------------------------------------------ loop
    def run(self):
        io = self.io
        io.send(f"# RTIACQ-REF boot fw={FW}\n")
        self._last_valid = io.now
        line = bytearray()
        overflow = framing = False
        while True:
            deadline = min(self._last_valid + self.wdt_s, self._lit_since + self.maxon_s)
            b = yield Read(max(0.0, deadline - io.now))
            if b is None:
                self._check_timers()
                continue
            if b == 0x0A:
                summed = b"*" in line  # a request with a checksum gets one back
                if overflow:
                    self._reply(self._tag_of(line), summed, "ERR 5 line too long")
                elif framing:
                    self._reply(self._tag_of(line), summed, "ERR 6 framing")
                else:
                    yield from self._line(bytes(line))
                line = bytearray()
                overflow = framing = False
                continue
            if len(line) >= MAX_LINE - 1:
                overflow = True
                continue
            if not (0x20 <= b <= 0x7E or b == 0x0D):
                framing = True
            line.append(b)

    def _check_timers(self) -> None:
        now = self.io.now
        if now >= self._last_valid + self.wdt_s:
            self.io.event("watchdog", None)
            self._all_off()
            self.tripped = 1
            self._last_valid = now
        if now >= self._lit_since + self.maxon_s:
            self.io.event("maxon", self.led)
            self._all_off()
            self.tripped = 1

    def _all_off(self) -> None:
        self.led = 0
        self.level = 0
        self._lit_since = INF
        self.io.set_lit(())

    # ---------------------------------------------------------------- parsing
    @staticmethod
    def _tag_of(line: bytes) -> str | None:
        if line.startswith(b"@"):
            digits = line[1:].split(b" ", 1)[0]
            if 1 <= len(digits) <= 5 and digits.isdigit():
                return digits.decode()
        return None

    def _line(self, raw: bytes):
        if raw.endswith(b"\r"):
            raw = raw[:-1]
        if raw == b"":
            return  # an empty line is ignored, no reply
        self.io.command()
        text = raw.decode("ascii")
        tag = None
        body = text
        if text.startswith("@"):
            head, _, rest = text.partition(" ")
            if 1 <= len(head) - 1 <= 5 and head[1:].isdigit() and rest:
                tag, body = head[1:], rest
            else:
                self._reply(None, None, "ERR 1 unknown command")
                return
        want_sum = None
        if "*" in body:
            star = text.rindex("*")
            given = text[star + 1:]
            body = body[:body.rindex("*")]
            want_sum = given
            calc = f"{checksum(text[:star].encode()):02X}"
            if len(given) != 2 or given != calc:
                self._reply(tag, True, "ERR 4 checksum")
                return
        reply = yield from self._execute(body.split(" "))
        if reply.startswith("OK"):
            self._last_valid = self.io.now
        self._reply(tag, want_sum is not None, reply)

    def _reply(self, tag: str | None, with_sum: bool | None, text: str):
        line = (f"@{tag} " if tag is not None else "") + text
        if with_sum:
            line += f"*{checksum(line.encode()):02X}"
        self.io.send(line + "\n")

    # ---------------------------------------------------------------- commands
    def _execute(self, words: list[str]):
        cmd, args = words[0], words[1:]
        nums = []
        for a in args:
            if not a.isdigit():
                nums = None
                break
            nums.append(int(a))
        simple = {"ID?": 0, "OFF": 0, "SETTLE?": 0, "STATUS?": 0, "WDT?": 0, "MAXON?": 0,
                  "PING": 0, "LED": 2, "SHUTTER": 1, "FOCUS": 1, "WDT": 1, "MAXON": 1, "BAND": 1}
        if cmd not in simple:
            return "ERR 1 unknown command"
        if len(args) != simple[cmd] or (cmd != "BAND" and args and nums is None):
            return "ERR 2 bad argument"
        if cmd == "ID?":
            return (f"OK model=RTIACQ-REF fw={FW} proto=1 leds={LEDS} "
                    f"bands={','.join(BANDS)}")
        if cmd == "PING":
            return "OK"
        if cmd == "OFF":
            self._all_off()
            self.io.event("focus", 0)
            return "OK"
        if cmd == "SETTLE?":
            return f"OK settle_ms={int(self.io.knobs.settle_ms)}"
        if cmd == "STATUS?":
            tripped, self.tripped = self.tripped, 0
            return (f"OK band={BANDS[self.band]} led={self.led} level={self.level} "
                    f"wdt={int(self.wdt_s)} tripped={tripped} temp={self.temp}")
        if cmd == "WDT?":
            return f"OK wdt={int(self.wdt_s)}"
        if cmd == "MAXON?":
            return f"OK maxon={int(self.maxon_s)}"
        if cmd in ("WDT", "MAXON"):
            if not 1 <= nums[0] <= 600:
                return "ERR 3 out of range"
            if cmd == "WDT":
                self.wdt_s = float(nums[0])
            else:
                self.maxon_s = float(nums[0])
            return "OK"
        if cmd == "BAND":
            if args[0] not in BANDS:
                return "ERR 3 out of range"
            self.band = BANDS.index(args[0])
            self._all_off()
            return "OK"
        if cmd in ("SHUTTER", "FOCUS"):
            ms = nums[0]
            if not 1 <= ms <= 30000:
                return "ERR 3 out of range"
            if cmd == "SHUTTER":
                self.io.shutter(ms)
            else:
                self.io.event("focus", ms)
            yield Delay(ms / 1000.0)
            return "OK"
        n, level = nums
        if not (1 <= n <= LEDS and 0 <= level <= 255):
            return "ERR 3 out of range"
        if level == 0:
            self._all_off()
            return "OK"
        index = self.band * LEDS + (n - 1)
        self.led, self.level = n, level
        self._lit_since = self.io.now
        self.io.set_lit((index,))
        if index in self.io.knobs.dead_led:
            yield Delay(self.io.knobs.settle_ms / 1000.0)
            self._all_off()
            return f"ERR 9 led fault led={n}"
        return "OK"


def factory(io) -> RtiacqFirmware:
    return RtiacqFirmware(io)
