"""Build the nominal ``dome.json`` files of the supported controllers (package data of
``rtiacq.core``: ``rtiacq/core/domes/<model>.json``), from what DEVICES.md documents.

Only LED counts, bands, rings and columns are documented; elevations, azimuths and radii
below are our nominal choices, so every file says ``"nominal": true``. Regenerate with
``python -m drivers.domes.nominal``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from rtiacq.core.dome import DomeGeometry, Led, even_directions, write_dome_json
from rtiacq.core.geometry import direction_from_angles


def _led(index: int, band: str, az_deg: float, el_deg: float, radius_mm: float) -> Led:
    d = np.asarray(direction_from_angles(az_deg, el_deg), dtype=np.float64).reshape(3)
    return Led(index, band, tuple(float(round(v, 3)) for v in d * radius_mm))


def _grid(model, bands, radius_mm, *, rings=8, per_ring=8, offsets=(0.0,), order=None):
    leds = []
    for b, band in enumerate(bands):
        for k in range(rings * per_ring):
            ring, col = order(k) if order else divmod(k, per_ring)
            el = 10.0 + 70.0 * ring / max(1, rings - 1)
            az = 360.0 * col / per_ring + offsets[b % len(offsets)]
            leds.append(_led(b * rings * per_ring + k, band, az, el, radius_mm))
    return DomeGeometry(model=model, nominal=True, radius_mm=radius_mm, leds=tuple(leds))


def _gwu_order(k: int) -> tuple[int, int]:
    ident = k + 1  # LED id 1–64 (ledObj.cpp): column = id mod 8 (8 when 0), row = (id+8−c)/8
    c = ident % 8 or 8
    r = (ident + 8 - c) // 8
    return r - 1, c - 1


def nominal_domes() -> dict[str, DomeGeometry]:
    domes = {
        "rtiacq": _grid("rtiacq", ("WHITE", "UV365", "IR940"), 300.0, offsets=(0.0, 4.0, -4.0)),
        "gwu": _grid("gwu", ("UV365", "WHITE", "IR945"), 250.0, offsets=(4.0, 0.0, -4.0),
                     order=_gwu_order),
    }
    nab = list(_grid("nab", ("WHITE",), 200.0).leds)
    nab.append(Led(64, "UV365", (0.0, 0.0, 200.0)))  # the UV string, placed at the zenith
    domes["nab"] = DomeGeometry("nab", True, 200.0, tuple(nab))
    # RTIPy: LoLShield rows 0–7 (rings) × columns 3–12 (meridians), first 72 positions
    rtipy = [_led(i, "WHITE", 36.0 * (i % 10), 10.0 + 10.0 * (i // 10), 100.0) for i in range(72)]
    domes["rtipy"] = DomeGeometry("rtipy", True, 100.0, tuple(rtipy))
    for model, n, radius in (("minirti", 64, 150.0), ("elexol", 76, 300.0)):
        d = even_directions(n) * radius
        domes[model] = DomeGeometry(model, True, radius, tuple(
            Led(i, "WHITE", tuple(float(round(v, 3)) for v in p)) for i, p in enumerate(d)))
    return domes


def main(argv: list[str] | None = None) -> int:
    out = Path(argv[0]) if argv else Path(__file__).resolve().parents[2] / "rtiacq/core/domes"
    for model, dome in nominal_domes().items():
        write_dome_json(out / f"{model}.json", dome)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main(sys.argv[1:]))
