"""Grouping highlight spots into trails: the spots one sphere leaves over the stack.

Spots are (K, 3) ``u, v, frame`` in the reduced stack's pixels, sorted by frame, as
:func:`calibration.sphere_detect.highlight_blobs` gives them (its first three columns; the
largest 16 a frame, :func:`~calibration.sphere_detect.largest_spots`, for linked trails).

Two ways, for two kinds of frame:

- :func:`linked_trails`: spots close to one another, linked at several distances. It works
  when each frame shows few spots besides the spheres' highlights.
- :func:`lone_spot_trails`: for frames full of glints (a metal or gilded relief shows
  hundreds), where linking joins the whole frame into one group. A sphere's highlight is
  the one spot of its frame on the sphere: a disc inside the sphere that holds its trail
  holds exactly one spot in (nearly) every frame, while a disc on the relief holds none in
  some frames and several in others.
"""

from __future__ import annotations

import cv2
import numpy as np

#: link distances of :func:`linked_trails` (fractions of the frame's larger side)
LINK_FRACTIONS = (0.02, 0.05, 0.12)

#: disc radii of :func:`lone_spot_trails` grow by this factor
_RADIUS_STEP = 1.4


def linked_trails(spots: np.ndarray, shape: tuple[int, int]) -> list[np.ndarray]:
    """Groups of spots that may be one sphere's highlight trail, linked at several distances.

    Few lights on a large sphere leave highlights far apart, so a trail linked at 2 % of
    the frame breaks up; linked at 5 % and 12 % it holds together (and may take in a
    neighbour's glints: the circle search and the checks after it sort that out). Spots
    up to twice the link distance + 2 px apart are linked (as the pixel discs of that
    radius that an 8-connected dilation joins).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    tree = cKDTree(spots[:, :2])
    groups: list[np.ndarray] = []
    seen: set[bytes] = set()
    for frac in LINK_FRACTIONS:
        link = max(3, int(round(frac * max(shape))))
        pairs = tree.query_pairs(2.0 * link + 2.0, output_type="ndarray")
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                           shape=(len(spots),) * 2)
        ncl, labels = connected_components(graph, directed=False)
        for k in range(ncl):
            member = labels == k
            key = np.packbits(member).tobytes()
            if key not in seen:  # the same group at a longer link: searched once
                seen.add(key)
                groups.append(spots[member])
    return groups


def lone_spot_trails(spots: np.ndarray, shape: tuple[int, int], *, min_radius_px: float,
                     max_radius_px: float, min_frames: int,
                     max_trails: int = 16) -> list[np.ndarray]:
    """Trails in cluttered frames: the spots of discs that hold exactly one spot in at least
    ``min_frames`` frames.

    Discs of radius ``min_radius_px`` … ``max_radius_px`` (steps of 1.4×) are tried at every
    position of a grid of a quarter radius (spots counted by their grid cell). Of the discs
    that hold one spot in enough frames, those with the most such frames are taken first,
    the largest of equals; each gives the spots inside it unless most of them are in a
    trail taken already. At most ``max_trails``.
    """
    h, w = shape
    frames = spots[:, 2].astype(np.int64)
    by_frame = [np.flatnonzero(frames == i) for i in np.unique(frames)]
    discs: list[tuple[int, float, np.ndarray]] = []  # lone frames, radius, its spots
    rho = max(float(min_radius_px), 2.0)
    while rho <= max_radius_px:
        cell = max(1.0, rho / 4.0)
        gh, gw = int(np.ceil(h / cell)), int(np.ceil(w / cell))
        k = int(np.ceil(rho / cell))
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * k + 1, 2 * k + 1))
        kernel = disc.astype(np.float32)
        gu = np.clip((spots[:, 0] / cell).astype(np.int64), 0, gw - 1)
        gv = np.clip((spots[:, 1] / cell).astype(np.int64), 0, gh - 1)
        lone = np.zeros((gh, gw), np.float32)
        for sel in by_frame:
            count = np.zeros((gh, gw), np.float32)
            np.add.at(count, (gv[sel], gu[sel]), 1.0)
            inside = cv2.filter2D(count, -1, kernel, borderType=cv2.BORDER_CONSTANT)
            lone += np.abs(inside - 1.0) < 0.5
        best = cv2.dilate(lone, disc, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        for pv, pu in np.argwhere((lone >= min_frames) & (lone >= best)):
            du, dv = gu - pu + k, gv - pv + k  # the spots the disc counted
            near = (du >= 0) & (du <= 2 * k) & (dv >= 0) & (dv <= 2 * k)
            member = np.zeros(len(spots), bool)
            member[near] = disc[dv[near], du[near]] > 0
            discs.append((int(lone[pv, pu]), rho, member))
        rho *= _RADIUS_STEP
    # the largest of the discs with the most lone frames holds the whole trail; a disc
    # whose spots are mostly in a trail taken already is that trail again
    discs.sort(key=lambda d: (-d[0], -d[1]))
    taken = np.zeros(len(spots), bool)
    trails: list[np.ndarray] = []
    for _n, _rho, member in discs:
        if taken[member].sum() * 2 < member.sum():
            trails.append(spots[member])
            taken |= member
            if len(trails) == max_trails:
                break
    return trails
