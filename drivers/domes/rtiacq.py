"""Driver for the rtiacq reference protocol (DEVICES.md §2, version 1).

Tagged request lines with an XOR checksum, one reply per request, ``#`` boot comments
ignored, resync by bare LF + ``PING`` (rule 3), reopen waits for the boot line (rule 4),
0.5 s reply timeout plus the pulse time (rule 5), watchdog kept alive with ``PING``.
"""

from __future__ import annotations

from drivers.domes.base import DomeDriver, DomeIdentity
from drivers.errors import DeviceTimeout, LedFault, ProtocolError
from rtiacq.core.errors import DeviceError


def checksum(text: str) -> str:
    """Two upper-case hex digits: XOR of every byte of ``text``."""
    x = 0
    for b in text.encode("ascii"):
        x ^= b
    return f"{x:02X}"


class RtiacqDriver(DomeDriver):
    """§2 controller. ``led_count`` = LEDs per band × bands; index = band·leds + (n − 1)."""

    MODEL = "rtiacq"
    BAUDRATE = 115200
    LED_COUNT = 192
    BANDS = ("WHITE", "UV365", "IR940")
    HAS_LEVELS = True
    HAS_SHUTTER = True
    TIMEOUT_S = 0.5
    BOOT_WAIT_S = 2.0

    def __init__(self, url: str, *, checksums: bool = True, **kw) -> None:
        super().__init__(url, **kw)
        self.checksums = checksums
        self._tag = 0
        self._band: int | None = None
        self.leds_per_band = 64
        self.settle_ms = 20
        self.wdt_s = 10.0
        self._last_request = 0.0

    @property
    def settle_s(self) -> float:
        return self.settle_ms / 1000.0

    # --------------------------------------------------------------- framing
    def _next_tag(self) -> int:
        self._tag = self._tag % 99999 + 1
        return self._tag

    def _send_line(self, text: str, tag: int) -> None:
        line = f"@{tag} {text}"
        if self.checksums:
            line += "*" + checksum(line)
        self.transport.write(line.encode("ascii") + b"\n")
        self._last_request = self.clock.now()

    def _read_reply(self, tag: int, timeout_s: float) -> str:
        """The reply line carrying ``tag`` (others and ``#`` lines skipped): its body."""
        clock = self.clock
        deadline = clock.now() + timeout_s
        while True:
            left = deadline - clock.now()
            if left <= 0:
                raise self._error(DeviceTimeout, f"no reply to request @{tag} within "
                                  f"{timeout_s:g} s")
            raw = self.transport.read_until(b"\n", left, what=f"reply to @{tag}")
            try:
                line = raw.decode("ascii").rstrip("\r\n")
            except UnicodeDecodeError:
                continue  # junk: keep looking for our tag
            if line.startswith("#") or not line.startswith("@"):
                continue
            head, _, rest = line.partition(" ")
            if head != f"@{tag}":
                continue
            if "*" in line:
                star = line.rindex("*")
                if line[star + 1:] != checksum(line[:star]):
                    raise self._error(ProtocolError, f"garbled reply {line!r} (checksum)")
                rest = rest[:rest.rindex("*")]
            elif self.checksums:
                raise self._error(ProtocolError, f"garbled reply {line!r} (checksum missing)")
            return rest

    def request(self, text: str, *, extra_timeout_s: float = 0.0) -> str:
        """Send one request, return the reply body (``OK …``); ``ERR`` replies raise."""
        tag = self._next_tag()
        self._send_line(text, tag)
        body = self._read_reply(tag, self.timeout_s + extra_timeout_s)
        if body.startswith("OK"):
            return body
        if body.startswith("ERR 9"):
            raise self._error(LedFault, f"controller reports an LED fault: {body!r} "
                              f"(after {text!r}); the LED was switched off", led=-1)
        if body.startswith("ERR 8"):
            raise self._error(DeviceError, f"controller refused {text!r}: over temperature")
        raise self._error(ProtocolError, f"controller answered {body!r} to {text!r}")

    # ------------------------------------------------------------ handshake
    def _resync(self) -> None:
        """Rule 3: bare LF, discard input, ``PING`` with a fresh tag, read to its reply."""
        t = self.transport
        t.write(b"\n")
        t.flush_input()
        tag = self._next_tag()
        self._send_line("PING", tag)
        body = self._read_reply(tag, self.timeout_s)
        if not body.startswith("OK"):
            raise self._error(ProtocolError, f"resync: PING answered {body!r}")

    def _recover(self) -> None:
        try:
            self._resync()
        except DeviceTimeout:
            raise self._error(DeviceTimeout, "device lost: no reply after a resync") from None

    def _retrying(self, text: str) -> str:
        """``request`` with rule 5's resync between tries (used while connecting)."""
        last = None
        for _ in range(self.retries + 1):
            try:
                return self.request(text)
            except (DeviceTimeout, ProtocolError) as exc:
                last = exc
                try:
                    self._resync()
                except (DeviceTimeout, ProtocolError):
                    pass
        raise last

    def _handshake(self) -> DomeIdentity:
        t = self.transport
        clock = self.clock
        deadline = clock.now() + self.BOOT_WAIT_S
        banner = b""
        while clock.now() < deadline:  # rule 4: the '#' boot line or 2 s
            chunk = t.read(1, deadline - clock.now())
            banner += chunk
            if b"# RTIACQ-REF" in banner and banner.endswith(b"\n"):
                break
        self._band = None
        try:
            self._resync()
        except (DeviceTimeout, ProtocolError):
            pass  # _retrying resyncs again
        try:
            body = self._retrying("ID?")
        except (DeviceTimeout, ProtocolError) as exc:
            raise self._error(DeviceTimeout, f"no answer to ID? ({exc.detail})") from None
        fields = dict(kv.split("=", 1) for kv in body.split()[1:] if "=" in kv)
        if fields.get("proto") != "1" or "leds" not in fields:
            raise self._error(ProtocolError, f"unsupported identity {body!r} (need proto=1)")
        self.leds_per_band = int(fields["leds"])
        bands = tuple(fields.get("bands", "WHITE").split(","))
        self.settle_ms = int(self._retrying("SETTLE?").split("=")[1])
        self.wdt_s = float(self._retrying("WDT?").split("=")[1])
        return DomeIdentity(model="rtiacq", firmware=fields.get("fw"),
                            led_count=self.leds_per_band * len(bands), bands=bands,
                            evidence=f"ID? → {body}", confidence="certain")

    # ------------------------------------------------------------ operations
    def _led_on(self, index: int, level: int, on_time_s: float | None) -> None:
        band, n = divmod(index, self.leds_per_band)
        if band != self._band:
            self.request(f"BAND {self.bands[band]}")
            self._band = band
        try:
            self.request(f"LED {n + 1} {level}")
        except LedFault:
            raise self._error(LedFault, f"LED {index} (device LED {n + 1}, band "
                              f"{self.bands[band]}) does not light: the controller senses no "
                              f"LED current (ERR 9); it was switched off", led=index) from None

    def _all_off(self) -> None:
        self.request("OFF")

    def _shutter(self, ms: float) -> None:
        self.request(f"SHUTTER {int(round(ms))}", extra_timeout_s=ms / 1000.0)

    def status(self) -> dict[str, str]:
        """``STATUS?`` as a dict (reading clears ``tripped``)."""
        body = self._guarded(self.request, "STATUS?")
        return dict(kv.split("=", 1) for kv in body.split()[1:])

    def keep_alive(self) -> None:
        """``PING`` before the watchdog runs out; if it already has, say so (typed error)."""
        with self.transport.lock:
            idle = self.clock.now() - self._last_request
            if idle < self.wdt_s:
                self._guarded(self.request, "PING")
                return
            st = self.status()
            if st.get("tripped") == "1":
                self.lit = None
                raise self._error(DeviceError, f"watchdog tripped: no request for {idle:.1f} s "
                                  f"(WDT {self.wdt_s:g} s), the controller switched every LED "
                                  f"off", hint="call keep_alive() more often")
