"""Mapping artefacts of real SLAM maps, drawn onto clean training images.

Real gmapping maps (``../shared/maps/real_sequences``) carry specks that simulated and published maps
mostly lack: lone occupied pixels inside free space (people, chair legs, scan-matching noise), lone
unknown pixels where no beam landed, and thin free rays shot through gaps into the unknown. None of
them changes whether a map is explored (the final map of a real run has them too), so they are drawn
onto training images as label-preserving augmentation, with a density drawn per image.
"""

from __future__ import annotations

import cv2
import numpy as np

from explorekit.nn.render import FREE_GREY, OCCUPIED_GREY, UNKNOWN_GREY

OCCUPIED_SPECKS = (0.0, 0.03)   # share of free pixels turned occupied
UNKNOWN_SPECKS = (0.0, 0.02)    # share of free pixels turned unknown
RAYS = (0, 8)                   # free rays per image
RAY_LENGTH = (0.02, 0.15)       # ray length, share of the image side


def draw_artefacts(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A copy of a three-level map image (0 / 205 / 254) with specks and free rays drawn at random densities."""
    out = image.copy()
    free_rows, free_cols = np.nonzero(image == FREE_GREY)
    if free_rows.size == 0:
        return out
    for level, (low, high) in ((OCCUPIED_GREY, OCCUPIED_SPECKS), (UNKNOWN_GREY, UNKNOWN_SPECKS)):
        n = int(rng.binomial(free_rows.size, rng.uniform(low, high)))
        pick = rng.integers(free_rows.size, size=n)
        out[free_rows[pick], free_cols[pick]] = level
    _draw_rays(out, image, rng)
    return out


def _draw_rays(out: np.ndarray, image: np.ndarray, rng: np.random.Generator) -> None:
    """Free rays from free pixels that touch the unknown, drawn over unknown pixels only (walls stay whole)."""
    free = (image == FREE_GREY).astype(np.uint8)
    unknown = image == UNKNOWN_GREY
    border = (cv2.dilate(unknown.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0) & (free > 0)
    rows, cols = np.nonzero(border)
    if rows.size == 0:
        return
    side = image.shape[0]
    for _ in range(int(rng.integers(RAYS[0], RAYS[1] + 1))):
        k = int(rng.integers(rows.size))
        angle, length = rng.uniform(0, 2 * np.pi), rng.uniform(*RAY_LENGTH) * side
        steps = np.arange(1, int(length) + 1)
        r = np.round(rows[k] + steps * np.sin(angle)).astype(int)
        c = np.round(cols[k] + steps * np.cos(angle)).astype(int)
        inside = (r >= 0) & (r < side) & (c >= 0) & (c < image.shape[1])
        r, c = r[inside], c[inside]
        hits = np.nonzero(image[r, c] == OCCUPIED_GREY)[0]
        stop = hits[0] if hits.size else r.size
        r, c = r[:stop], c[:stop]
        keep = unknown[r, c]
        out[r[keep], c[keep]] = FREE_GREY
