"""Mapping artefacts of real SLAM maps, drawn onto clean training images.

Real gmapping maps (``../shared/maps/real_sequences``) carry specks that simulated and published maps
mostly lack: lone occupied pixels inside free space (people, chair legs, scan-matching noise), lone
unknown pixels where no beam landed, and thin free rays shot through gaps into the unknown. None of
them changes whether a map is explored (the final map of a real run has them too), so they are drawn
onto training images as label-preserving augmentation, with a density drawn per image.

The rays come in two styles. ``single``: lone rays in random directions, walls left whole. ``fans``:
what the real runs show through windows and open doors, a fan of rays from one point of the known map's
outer border (an opening, or a window that the fan clears in an outer wall) spreading over a few
degrees, pointing away from the known map and reaching far into the unknown (the LiDAR's range).
``mixed`` draws one of the two per image, fans with probability ``MIXED_FAN_SHARE``: fans on half the
images that ``fans`` puts them on, the rest keeping the lone rays.
The `not-explored` Grad-CAM of a classifier trained without them lights up on such fans in the real
runs' last snapshots, which are explored.
"""

from __future__ import annotations

import cv2
import numpy as np

from explorekit.nn.render import FREE_GREY, OCCUPIED_GREY, UNKNOWN_GREY

OCCUPIED_SPECKS = (0.0, 0.03)   # share of free pixels turned occupied
UNKNOWN_SPECKS = (0.0, 0.02)    # share of free pixels turned unknown
RAYS = (0, 8)                   # free rays per image (style single)
RAY_LENGTH = (0.02, 0.15)       # ray length, share of the image side (style single)
RAY_STYLES = ("single", "fans", "mixed")
MIXED_FAN_SHARE = 0.5           # style mixed: share of images whose rays come as fans
FANS = (0, 4)                   # fans per image
FAN_RAYS = (3, 24)              # rays per fan
FAN_SPREAD_DEG = (2.0, 25.0)    # angle a fan spans
FAN_LENGTH = (0.04, 0.25)       # ray length, share of the image side
FAN_AIM_JITTER_DEG = 35.0       # a fan's axis: away from the known map, give or take this
FAN_UNKNOWN_SHARE = 0.01        # a fan starts next to an unknown region at least this share of the image
FAN_WINDOW_PX = 3               # a fan from an outer wall clears the wall pixels of its first steps (glass)


def draw_artefacts(image: np.ndarray, rng: np.random.Generator, rays: str = "single") -> np.ndarray:
    """A copy of a three-level map image (0 / 205 / 254) with specks and free rays (style ``rays``) drawn at random densities."""
    if rays not in RAY_STYLES:
        raise ValueError(f"rays={rays!r}: expected one of {RAY_STYLES}")
    if rays == "mixed":
        rays = "fans" if rng.random() < MIXED_FAN_SHARE else "single"
    out = image.copy()
    free_rows, free_cols = np.nonzero(image == FREE_GREY)
    if free_rows.size == 0:
        return out
    for level, (low, high) in ((OCCUPIED_GREY, OCCUPIED_SPECKS), (UNKNOWN_GREY, UNKNOWN_SPECKS)):
        n = int(rng.binomial(free_rows.size, rng.uniform(low, high)))
        pick = rng.integers(free_rows.size, size=n)
        out[free_rows[pick], free_cols[pick]] = level
    (_draw_fans if rays == "fans" else _draw_rays)(out, image, rng)
    return out


def _beside(unknown: np.ndarray) -> np.ndarray:
    """The pixels with an 8-neighbour in the ``unknown`` mask (or in it)."""
    return cv2.dilate(unknown.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0


def _large_unknown(image: np.ndarray, min_share: float) -> np.ndarray:
    """The unknown regions of at least ``min_share`` of the image: the unknown around the map, not a speck or a pocket."""
    _, regions, stats, _ = cv2.connectedComponentsWithStats((image == UNKNOWN_GREY).astype(np.uint8), connectivity=8)
    large = np.nonzero(stats[:, cv2.CC_STAT_AREA] >= min_share * image.size)[0]
    return np.isin(regions, large[large > 0])


def _draw_ray(out: np.ndarray, image: np.ndarray, row: int, col: int, angle: float, length: float, glass: int = 0) -> None:
    """One free ray from (row, col) at ``angle`` over the unknown pixels of ``image``, stopping at its first
    wall; the walls of its first ``glass`` steps it passes and clears (a window)."""
    steps = np.arange(1, int(length) + 1)
    r = np.round(row + steps * np.sin(angle)).astype(int)
    c = np.round(col + steps * np.cos(angle)).astype(int)
    inside = (r >= 0) & (r < image.shape[0]) & (c >= 0) & (c < image.shape[1])
    r, c, steps = r[inside], c[inside], steps[inside]
    walls = image[r, c] == OCCUPIED_GREY
    hits = np.nonzero(walls & (steps > glass))[0]
    stop = hits[0] if hits.size else r.size
    r, c, walls = r[:stop], c[:stop], walls[:stop]
    keep = (image[r, c] == UNKNOWN_GREY) | walls
    out[r[keep], c[keep]] = FREE_GREY


def _draw_fans(out: np.ndarray, image: np.ndarray, rng: np.random.Generator) -> None:
    """Fans of free rays from the known map's outer border, each aimed down its density gradient: from a
    free pixel there (an opening), or through a window in an outer wall."""
    outer = _beside(_large_unknown(image, FAN_UNKNOWN_SHARE))
    openings, windows = np.nonzero(outer & (image == FREE_GREY)), np.nonzero(outer & (image == OCCUPIED_GREY))
    rows, cols = np.concatenate([openings[0], windows[0]]), np.concatenate([openings[1], windows[1]])
    if rows.size == 0:
        return
    side = image.shape[0]
    known = cv2.blur((image != UNKNOWN_GREY).astype(np.float32), (side // 16 + 1, side // 16 + 1))
    grad_rows, grad_cols = cv2.Sobel(known, cv2.CV_32F, 0, 1), cv2.Sobel(known, cv2.CV_32F, 1, 0)
    for _ in range(int(rng.integers(FANS[0], FANS[1] + 1))):
        k = int(rng.integers(rows.size))
        row, col = int(rows[k]), int(cols[k])
        glass = FAN_WINDOW_PX if image[row, col] == OCCUPIED_GREY else 0
        axis = np.arctan2(-grad_rows[row, col], -grad_cols[row, col]) + np.deg2rad(rng.uniform(-FAN_AIM_JITTER_DEG, FAN_AIM_JITTER_DEG))
        spread = np.deg2rad(rng.uniform(*FAN_SPREAD_DEG))
        length = rng.uniform(*FAN_LENGTH) * side
        if glass:
            out[row, col] = FREE_GREY
        for angle in axis + np.linspace(-spread / 2, spread / 2, int(rng.integers(FAN_RAYS[0], FAN_RAYS[1] + 1))):
            _draw_ray(out, image, row, col, float(angle), length * rng.uniform(0.7, 1.0), glass)


def _draw_rays(out: np.ndarray, image: np.ndarray, rng: np.random.Generator) -> None:
    """Lone free rays in random directions from free pixels that touch the unknown (walls stay whole)."""
    rows, cols = np.nonzero(_beside(image == UNKNOWN_GREY) & (image == FREE_GREY))
    if rows.size == 0:
        return
    for _ in range(int(rng.integers(RAYS[0], RAYS[1] + 1))):
        k = int(rng.integers(rows.size))
        angle, length = rng.uniform(0, 2 * np.pi), rng.uniform(*RAY_LENGTH) * image.shape[0]
        _draw_ray(out, image, int(rows[k]), int(cols[k]), float(angle), length)
