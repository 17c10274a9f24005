"""The simulator knobs of DEVICES.md §2a, parsed from an ``rtisim://`` URL query."""

from __future__ import annotations

import urllib.parse
from dataclasses import dataclass, field, fields, replace

MODELS = ("rtiacq", "elexol", "gwu", "nab", "rtipy", "minirti")

_BOOT_DEFAULT_MS = {"elexol": 0, "rtiacq": 500}
_WATCHDOG_DEFAULT_MS = {"rtiacq": 10000}


@dataclass(frozen=True)
class Knobs:
    """Every §2a knob (times in virtual milliseconds unless named otherwise)."""

    model: str
    time_scale: float = 1.0
    boot_ms: float = 1000.0
    boot_loss: int = 0
    latency_ms: float = 0.0
    latency_spike_ms: float = 0.0
    spike_every: int = 0
    drop_every: int = 0
    garble_every: int = 0
    vanish_after: int = 0
    back_after_ms: float = 0.0
    watchdog_ms: float = 0.0
    dead_led: tuple[int, ...] = field(default_factory=tuple)
    seed: int = 0
    settle_ms: float = 20.0
    frame_timeout_ms: float = 100.0
    ident: str = "USB I/O 24R1"
    led_map: str = ""  # elexol: path of an RTI Acquire led-maps.txt (nominal map when empty)

    @property
    def boot_s(self) -> float:
        return self.boot_ms / 1000.0


_INT = {"boot_loss", "spike_every", "drop_every", "garble_every", "vanish_after", "seed"}
_FLOAT = {"time_scale", "boot_ms", "latency_ms", "latency_spike_ms", "back_after_ms",
          "watchdog_ms", "settle_ms", "frame_timeout_ms"}
_TEXT = {"ident", "led_map"}


def default_knobs(model: str) -> Knobs:
    """The defaults of §2a for ``model``."""
    if model not in MODELS:
        raise ValueError(f"unknown simulated dome {model!r}; expected rtisim://<model> with "
                         f"<model> one of {', '.join(MODELS)}")
    return Knobs(model=model, boot_ms=float(_BOOT_DEFAULT_MS.get(model, 1000)),
                 watchdog_ms=float(_WATCHDOG_DEFAULT_MS.get(model, 0)))


def parse_url(url: str) -> Knobs:
    """``rtisim://<model>[?key=value&...]`` → :class:`Knobs`; ``ValueError`` when malformed."""
    parts = urllib.parse.urlsplit(url)
    if parts.scheme.lower() != "rtisim":
        raise ValueError(f"expected a URL of the form rtisim://<model>[?key=value...], got {url!r}")
    model = (parts.netloc or parts.path.strip("/")).lower()
    knobs = default_knobs(model)
    known = {f.name for f in fields(Knobs)} - {"model"}
    changes: dict[str, object] = {}
    for key, value in urllib.parse.parse_qsl(parts.query, keep_blank_values=True):
        if key not in known:
            raise ValueError(f"unknown rtisim option {key!r} in {url!r}; known: "
                             f"{', '.join(sorted(known))}")
        try:
            if key in _INT:
                changes[key] = int(value)
            elif key in _FLOAT:
                changes[key] = float(value)
            elif key in _TEXT:
                changes[key] = value
            else:  # dead_led
                changes[key] = tuple(int(v) for v in value.split(",") if v.strip() != "")
        except ValueError:
            raise ValueError(f"malformed value {value!r} for rtisim option {key!r} in {url!r}") \
                from None
        if key not in _TEXT and key != "dead_led" and float(changes[key]) < 0:
            raise ValueError(f"rtisim option {key!r} must not be negative in {url!r}")
    return replace(knobs, **changes)
