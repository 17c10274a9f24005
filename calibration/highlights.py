"""Sub-pixel highlight centre per sphere per frame (CALIBRATION.md §1b, rtiacq method).

Works on linear luminance inside the disc of normal tilt ≤ ``max_tilt_deg``: background =
median of the disc, blob = connected component of ``Y ≥ b + ½(p − b)`` holding the peak,
centre = ``(Y − b)``-weighted centroid over the blob dilated by 2 px; a clipped blob uses the
plain centroid of its saturated core and is flagged. A disc whose peak hardly rises above its
background is "in shadow" (no light from that sphere).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from calibration.circle import outline_at
from calibration.scan import StackScan
from calibration.spheres import Sphere, crop_box


@dataclass(frozen=True)
class Highlight:
    """One sphere's highlight in one frame (full-resolution pixels, u right, v down).

    ``position_px`` is None when in shadow; ``sigma_px`` the standard error of the centre;
    ``spread_px`` the blob's RMS radius (second moment); ``on_rim`` when the blob touches the
    search boundary (grazing light, less reliable).
    """

    sphere: int
    frame: int
    position_px: tuple[float, float] | None
    saturated: bool
    in_shadow: bool
    sigma_px: float
    spread_px: float
    peak: float
    on_rim: bool = False


_DILATE = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))


def locate_highlight(y: np.ndarray, disc: np.ndarray, *, saturated_level: float,
                     shadow_level: float, noise_floor: float = 1e-4) -> dict:
    """Highlight in one linear crop.

    Parameters
    ----------
    y : (h, w) float32 linear luminance.
    disc : (h, w) bool search disc.
    saturated_level : linear value at or above which a pixel counts as clipped.
    shadow_level : minimum peak excess over the background for a highlight to exist.

    Returns
    -------
    dict with ``position`` (u, v) in crop pixels or None, ``saturated``, ``sigma``,
    ``spread``, ``peak``, ``on_rim``.
    """
    vals = y[disc]
    b = float(np.median(vals))
    noise = max(float(1.4826 * np.median(np.abs(vals - b))), noise_floor)
    p = float(vals.max())
    if p - b < max(shadow_level, 8.0 * noise):
        return {"position": None, "saturated": False, "sigma": float("inf"),
                "spread": 0.0, "peak": p, "on_rim": False}
    ym = np.where(disc, y, b)
    sat = p >= saturated_level
    thr = saturated_level if sat else b + 0.5 * (p - b)
    mask = (ym >= thr).astype(np.uint8)
    n, lab, stats, _c = cv2.connectedComponentsWithStats(mask, connectivity=8)
    rim = cv2.erode(disc.astype(np.uint8), _DILATE, borderValue=0)
    if sat:
        k = _largest_clipped(lab, stats, rim)
    else:
        iv, iu = np.unravel_index(np.argmax(ym), ym.shape)
        k = int(lab[iv, iu])
    blob = (lab == k).astype(np.uint8)
    on_rim = bool(np.any(blob & (1 - rim)))
    # (Y − b)-weighted centroid over the blob grown by 2 px; for a clipped blob the weights
    # saturate at the clipping level, so the partly covered border pixels still place it
    # to sub-pixel (a binary centroid locks onto pixel centres)
    grown = cv2.dilate(blob, _DILATE) & disc.astype(np.uint8)
    vv, uu = np.nonzero(grown)
    w = np.clip(ym[vv, uu] - b, 0, max(thr - b, 0) if sat else None).astype(np.float64)
    sw = float(w.sum())
    if sw <= 0:
        return {"position": None, "saturated": sat, "sigma": float("inf"),
                "spread": 0.0, "peak": p, "on_rim": on_rim}
    cu = float((w * uu).sum() / sw)
    cv = float((w * vv).sum() / sw)
    d2 = (uu - cu) ** 2 + (vv - cv) ** 2
    spread = float(np.sqrt((w * d2).sum() / sw))
    if sat:
        # clipped-weight centroid: only the partly covered border pixels carry the sub-pixel
        # position, ~ 0.1 px / sqrt(perimeter) plus a floor for JPEG and blooming
        sigma = 0.1 / np.sqrt(max(len(uu), 1)) ** 0.5 + 0.02
    else:
        sigma = float(noise * np.sqrt(d2.sum()) / sw) + 0.03
    return {"position": (cu, cv), "saturated": sat, "sigma": sigma, "spread": spread,
            "peak": p, "on_rim": on_rim}


def _largest_clipped(labels: np.ndarray, stats: np.ndarray, inner: np.ndarray) -> int:
    """The label of the clipped blob that is the highlight: the largest, unless it reaches
    the search disc's boundary (outside ``inner``) while a blob of at least 2 px lies
    wholly inside it; then the largest of those. A bright background that clips beyond the
    rim leaks into the disc from its edge (a black sphere on gold, searched 1.8 px off its
    place: a 5773 px blob at the boundary beside the LED's 9 px one, the light 86° off);
    an LED's highlight at the boundary (a grazing light) is then the only one."""
    areas = stats[1:, cv2.CC_STAT_AREA]
    k = 1 + int(np.argmax(areas))
    touching = np.unique(labels[(inner == 0) & (labels > 0)])
    if k in touching:
        inside = [j for j in range(1, len(stats)) if j not in touching and areas[j - 1] >= 2]
        if inside:
            k = max(inside, key=lambda j: areas[j - 1])
    return k


def find_highlights(scan: StackScan, sphere: Sphere, *, max_tilt_deg: float = 50.0,
                    saturated_fraction: float = 0.98, shadow_fraction: float = 0.03,
                    offsets_px: np.ndarray | None = None,
                    outline_px: np.ndarray | None = None) -> list[Highlight]:
    """Highlights of one sphere in every frame of the scan.

    A frame whose disc peak is below ``shadow_fraction`` of the brightest highlight of the
    stack (or below 8 noise sigmas above the disc median) is in shadow. ``offsets_px``
    (N, 2): where the sphere sits in each frame relative to ``sphere.center_px`` (drift);
    positions are returned in each frame's own pixels. ``outline_px`` (K,): the rim's
    distance from ``sphere.center_px`` at K even angles from +u (towards +v), when it is
    not the circle (a pinhole camera's ellipse); the search region is then that outline
    scaled by sin(``max_tilt_deg``) instead of the disc.
    """
    n = scan.n_frames
    offs = np.zeros((n, 2)) if offsets_px is None else np.asarray(offsets_px, np.float64)
    tilt = np.sin(np.radians(max_tilt_deg))
    reach = sphere.radius_px if outline_px is None else float(np.nanmax(outline_px))
    crops = []
    for i in range(n):
        c = (sphere.center_px[0] + offs[i, 0], sphere.center_px[1] + offs[i, 1])
        u0, v0, u1, v1 = crop_box(c, reach, scan.size_px, margin=1.05)
        vv, uu = np.mgrid[0:v1 - v0, 0:u1 - u0]
        du, dv = uu - (c[0] - u0), vv - (c[1] - v0)
        edge = (sphere.radius_px if outline_px is None
                else outline_at(outline_px, np.arctan2(dv, du)))
        disc = np.hypot(du, dv) <= tilt * edge
        nat = scan.gray[i, v0:v1, u0:u1]
        crops.append((nat, disc, u0, v0))
    dtype = scan.gray.dtype
    peak_native = np.array([nat[disc].max() if disc.any() else 0 for nat, disc, _, _ in crops],
                           dtype=dtype)
    sat_level = float(scan.to_linear(np.array([int(np.ceil(saturated_fraction * scan.full_scale))],
                                               dtype=dtype))[0])
    peaks = scan.to_linear(peak_native)
    shadow = shadow_fraction * float(peaks.max())
    out = []
    for i, (nat, disc, u0, v0) in enumerate(crops):
        if not disc.any():
            out.append(Highlight(sphere.id, i, None, False, True, float("inf"), 0.0, 0.0))
            continue
        r = locate_highlight(scan.to_linear(nat), disc, saturated_level=sat_level,
                             shadow_level=shadow)
        pos = None if r["position"] is None else (r["position"][0] + u0, r["position"][1] + v0)
        out.append(Highlight(sphere.id, i, pos, bool(r["saturated"]), pos is None,
                             float(r["sigma"]), float(r["spread"]), float(r["peak"]),
                             bool(r["on_rim"])))
    return out
