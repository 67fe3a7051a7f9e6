"""Small unknown pockets inside a map drawn free before the classifier reads it.

A real SLAM map holds hundreds of small unknown pockets inside its free space: cells no beam happened
to hit, and the shadows behind furniture (one real-run snapshot here has 367 unknown components, 354
of them of at most 100 pixels). The label rule does not count them: missing free pixels in clusters
of at most 60 points at 15 % scale leave a map explored (``training.labels``). A classifier trained
on clean maps reads them as unexplored space instead. A checkpoint's ``render.speck_fraction``
names the largest pocket drawn free, as a share of the area of the square the map is framed in;
0 leaves the map as it is.
"""

from __future__ import annotations

import cv2
import numpy as np

from explorekit.nn.grey_levels import FREE_GREY, UNKNOWN_GREY
from explorekit.validation import check_range

# The label rule ignores clusters of up to 60 points at 15 % scale, about 2 700 pixels or 1 % of a
# 500 px image; a bound of 0.1 % keeps every filled pocket well inside what the labels ignore.
MAX_SPECK_FRACTION = 1e-3


def check_speck_fraction(who: str, value: float) -> None:
    """A named ``ConfigError`` for a ``speck_fraction`` outside [0, ``MAX_SPECK_FRACTION``]."""
    check_range(who, value, low=0.0, high=MAX_SPECK_FRACTION)


def speck_limit(side: float, speck_fraction: float) -> float:
    """The largest pocket drawn free in a square of ``side`` cells (or pixels): ``speck_fraction`` of its area."""
    check_speck_fraction("render speck_fraction", speck_fraction)
    return speck_fraction * side * side


def fill_specks(grey: np.ndarray, max_pixels: float) -> np.ndarray:
    """``grey`` (map grey levels, unknown = 205) with every unknown pocket of at most ``max_pixels`` drawn free (254).

    A pocket is a 4-connected component of unknown pixels that does not touch the image border, so the
    unknown around the map and every unknown region open to it stay unknown. Returns a copy when
    anything is filled, ``grey`` itself otherwise.
    """
    if max_pixels < 1:
        return grey
    unknown = (grey == UNKNOWN_GREY).astype(np.uint8)
    _, labels, stats, _ = cv2.connectedComponentsWithStats(unknown, connectivity=4)
    left, top = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_TOP]
    right, bottom = left + stats[:, cv2.CC_STAT_WIDTH], top + stats[:, cv2.CC_STAT_HEIGHT]
    rows, cols = grey.shape
    small = (stats[:, cv2.CC_STAT_AREA] <= max_pixels) & (left > 0) & (top > 0) & (right < cols) & (bottom < rows)
    small[0] = False  # label 0 is everything that is not unknown
    if not small.any():
        return grey
    out = grey.copy()
    out[small[labels]] = FREE_GREY
    return out
