"""The one interface every dome driver offers, and the shared safety/reconnect logic.

LED numbers are rtiacq's: 0-based and unique over the whole dome, all bands included
(``dome.json`` ``index``); each driver maps them to its device's own numbering.
"""

from __future__ import annotations

from dataclasses import dataclass

from drivers import safety
from drivers.errors import DeviceLost, DeviceTimeout, ProtocolError, Unsupported
from drivers.transport import Transport
from rtiacq.core.errors import DeviceError, InputError


@dataclass(frozen=True)
class DomeIdentity:
    """What a connected controller said about itself.

    ``evidence`` is the reply, banner or echo the model was recognised by; ``confidence``
    is ``"certain"`` (an identify reply or a banner), ``"likely"`` (an echo or reply that only
    this firmware gives) or ``"assumed"`` (the device has no identity; taken from the user).
    """

    model: str
    firmware: str | None
    led_count: int
    bands: tuple[str, ...]
    evidence: str
    confidence: str


class DomeDriver:
    """Base of the dome drivers. Subclasses implement the ``_`` hooks.

    Parameters
    ----------
    url : str
        Port name or pyserial URL (``rtisim://<model>`` once ``simulators`` is imported).
    dome : DomeGeometry or path, optional
        LED geometry; the model's nominal built-in ``dome.json`` when None.
    timeout_s : float, optional
        Reply timeout; the protocol's own default when None.
    reconnect_s : float
        How long (port clock) to keep trying to reopen a lost port before giving up.
    retries : int
        How many times one operation is retried after a recoverable fault.
    record : bool
        Keep the wire transcript in ``transport.transcript``.
    dtr, rts : bool, optional
        Modem-line states set before the port opens (``False`` for DTR avoids the Arduino
        reset on Windows only; drivers always assume a reset on open, DEVICES.md §6).
    """

    MODEL = ""
    BAUDRATE = 9600
    LED_COUNT = 0
    BANDS: tuple[str, ...] = ("WHITE",)
    HAS_LEVELS = False
    HAS_SHUTTER = False
    SHUTTER_MS_RANGE = (1.0, 30000.0)
    SETTLE_S = 0.0
    TIMEOUT_S = 0.5

    def __init__(self, url: str, *, dome=None, timeout_s: float | None = None,
                 reconnect_s: float = 5.0, retries: int = 3, record: bool = False,
                 dtr: bool | None = None, rts: bool | None = None) -> None:
        self.url = url
        self._dome = dome
        self.timeout_s = self.TIMEOUT_S if timeout_s is None else float(timeout_s)
        self.reconnect_s = float(reconnect_s)
        self.retries = int(retries)
        self.transport = Transport(url, baudrate=self.BAUDRATE, device=self.MODEL,
                                   record=record, dtr=dtr, rts=rts)
        self.identity: DomeIdentity | None = None
        self.lit: int | None = None

    # ---------------------------------------------------------------- public
    @property
    def clock(self):
        return self.transport.clock

    @property
    def led_count(self) -> int:
        return self.identity.led_count if self.identity else self.LED_COUNT

    @property
    def bands(self) -> tuple[str, ...]:
        return self.identity.bands if self.identity else self.BANDS

    @property
    def dome(self):
        """LED geometry: the ``dome`` given (a ``DomeGeometry`` or any file
        ``rtiacq.core.dome.read_dome`` reads), else the model's built-in nominal one."""
        from rtiacq.core.dome import DomeGeometry, builtin_dome, read_dome
        if self._dome is None:
            self._dome = builtin_dome(self.MODEL)
        elif not isinstance(self._dome, DomeGeometry):
            self._dome = read_dome(self._dome, model=self.MODEL)
        return self._dome

    @property
    def settle_s(self) -> float:
        """Time from LED on to stable light (seconds)."""
        return self.SETTLE_S

    def connect(self) -> DomeIdentity:
        """Open, handle the boot, identify, and switch every LED off."""
        with self.transport.lock:
            self.transport.open()
            safety.register(self)
            try:
                self.identity = self._handshake()
                self._guarded(self._all_off)
                self.lit = None
            except Exception:
                self.safe_off()
                raise
            return self.identity

    def close(self) -> None:
        """All off, then close the port."""
        try:
            if self.transport.is_open:
                self.all_off()
        finally:
            self.transport.close()
            safety.unregister(self)

    def __enter__(self):
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        if exc[0] is not None:
            self.safe_off()
        self.close()

    def led_on(self, index: int, *, level: int = 255, on_time_s: float | None = None) -> None:
        """Light LED ``index`` (0-based, all bands) alone; returns when it is lit.

        ``level`` 1–255 where the device has levels (else any level > 0 is full on);
        ``on_time_s`` is how long the caller will keep it lit (needed by devices whose LED
        times are fixed in advance, RTIPy).
        """
        if not 0 <= int(index) < self.led_count:
            raise InputError(f"LED {index} out of range for the {self.MODEL} dome "
                             f"(0…{self.led_count - 1})")
        if not 0 <= int(level) <= 255:
            raise InputError(f"LED level {level} out of range (0…255)")
        if level == 0:
            self.all_off()
            return
        self._guarded(self._led_on, int(index), int(level), on_time_s)
        self.lit = int(index)

    def all_off(self) -> None:
        """Every LED of every band off."""
        self._guarded(self._all_off)
        self.lit = None

    def shutter(self, ms: float) -> None:
        """Fire the dome's own shutter output for ``ms`` milliseconds."""
        if not self.HAS_SHUTTER:
            raise Unsupported("this dome has no shutter output the host can fire",
                              device=self.MODEL, port=self.url,
                              hint="use a serial-line or PTP camera trigger")
        lo, hi = self.SHUTTER_MS_RANGE
        if not lo <= float(ms) <= hi:
            raise InputError(f"shutter time {ms:g} ms out of range ({lo:g}…{hi:g} ms)")
        self._guarded(self._shutter, float(ms))

    def keep_alive(self) -> None:
        """Whatever the device needs to keep its state (watchdog); nothing by default."""

    def safe_off(self) -> None:
        """Best-effort all off that never raises (error paths, exit, signals)."""
        try:
            if self.transport.is_open:
                self._all_off()
                self.lit = None
        except Exception:  # noqa: BLE001 - safety path
            pass

    # ------------------------------------------------------------- machinery
    def _guarded(self, fn, *args, **kw):
        """Run one operation: retry recoverable faults, reconnect a lost port, and
        switch everything off before any error leaves the driver."""
        attempt = 0
        pending = None  # "recover" or "reconnect" before the next try
        while True:
            try:
                with self.transport.lock:
                    if pending == "reconnect":
                        self._reconnect()
                    elif pending == "recover":
                        self._recover()
                    pending = None
                    return fn(*args, **kw)
            except DeviceLost:
                attempt += 1
                if attempt > self.retries:
                    self.safe_off()
                    raise
                pending = "reconnect"
            except (DeviceTimeout, ProtocolError):
                attempt += 1
                if attempt > self.retries:
                    self.safe_off()
                    raise
                pending = "recover"
            except Exception:
                self.safe_off()
                raise

    def _reconnect(self) -> None:
        """Reopen the port and re-identify before going on (the device may have reset)."""
        self.transport.reopen(within_s=self.reconnect_s)
        ident = self._handshake()
        if self.identity is not None and ident.model != self.identity.model:
            raise DeviceError(f"after reconnecting, the port holds a {ident.model} dome, "
                              f"not {self.identity.model}", device=self.MODEL, port=self.url)
        self.identity = ident
        self._all_off()

    def _error(self, cls, message: str, **kw):
        return cls(message, device=self.MODEL, port=self.url, **kw)

    # ---------------------------------------------------------- device hooks
    def _handshake(self) -> DomeIdentity:  # pragma: no cover - abstract
        raise NotImplementedError

    def _identify(self) -> DomeIdentity:
        """The handshake without anything that changes the device (used by the probe)."""
        return self._handshake()

    def _led_on(self, index: int, level: int, on_time_s: float | None) -> None:
        raise NotImplementedError  # pragma: no cover

    def _all_off(self) -> None:
        raise NotImplementedError  # pragma: no cover

    def _shutter(self, ms: float) -> None:
        raise NotImplementedError  # pragma: no cover

    RECOVER_QUIET_S = 1.0

    def _recover(self) -> None:
        """Get back in step after a timeout or a garbled reply: wait until the line has
        been quiet for ``RECOVER_QUIET_S`` (late replies drain), then flush."""
        self.transport.listen(min_s=0.0, quiet_s=self.RECOVER_QUIET_S, max_s=4.0)
        self.transport.flush_input()
