"""A map image made by whole blocks of cells: the cheap rendering of a learned policy's observation.

``render_grid`` resizes a crop of arbitrary side to the image size (through the published 500 px
image for ``walls``), which costs about 30 ms per decision on a 65 × 86 m floor: a third of a
decision of the engine itself. A policy needs a map image it can read, not the termination
classifier's exact input, so ``render_blocks`` frames the known cells as ``render_grid`` does (known box
plus a margin in metres, centred square) but grows the square to a whole number k of cells per pixel.
Each pixel is then the mean grey of its k × k cells (rounded, as ``cv2.INTER_AREA`` does on integer
factors), drawn black when any of them is occupied, so a 10 cm wall stays a wall at any scale.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from explorekit.engine.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from explorekit.engine.transform import ImageTransform
from explorekit.nn.render import FREE_GREY, OCCUPIED_GREY, UNKNOWN_GREY, RenderedMap

# Cell state (int8 read as uint8: −1 → 255) → grey level; any other value reads as unknown.
_GREY_OF_STATE = np.full(256, UNKNOWN_GREY, dtype=np.uint8)
_GREY_OF_STATE[np.uint8(FREE)] = FREE_GREY
_GREY_OF_STATE[np.uint8(OCCUPIED)] = OCCUPIED_GREY


def block_frame(known: OccupancyGrid, size: int, margin_m: float) -> ImageTransform:
    """The transform of ``known``'s known box grown by ``margin_m`` into a centred square of ``size`` · k cells,
    k the fewest whole cells per pixel that hold it (the whole grid when no cell is known)."""
    if not (isinstance(size, (int, np.integer)) and 8 <= size <= 4096):
        raise ValueError(f"render size={size!r} must be an integer in [8, 4096]")
    if not (margin_m >= 0 and math.isfinite(margin_m)):
        raise ValueError(f"render margin_m={margin_m} must be finite and >= 0")
    rows = np.flatnonzero((known.data != UNKNOWN).any(axis=1))
    if rows.size:
        cols = np.flatnonzero((known.data != UNKNOWN).any(axis=0))
        margin = int(round(margin_m / known.resolution_m))
        r0, r1, c0, c1 = int(rows[0]) - margin, int(rows[-1]) + 1 + margin, int(cols[0]) - margin, int(cols[-1]) + 1 + margin
    else:
        r0, r1, c0, c1 = 0, known.shape[0], 0, known.shape[1]
    k = max(1, math.ceil(max(r1 - r0, c1 - c0) / size))
    side = k * size
    return ImageTransform(float(r0 - (side - (r1 - r0)) // 2), float(c0 - (side - (c1 - c0)) // 2), 1.0 / k, (size, size))


def render_blocks(known: OccupancyGrid, size: int = 128, margin_m: float = 10.0) -> RenderedMap:
    """``known`` as a ``size`` × ``size`` grey image of whole k × k blocks of cells (see the module docstring).

    Only the blocks that overlap the grid are computed; the rest of the square is unknown.
    """
    transform = block_frame(known, size, margin_m)
    k = round(1.0 / transform.scale)
    r0, c0 = int(transform.row_offset), int(transform.col_offset)
    rows, cols = known.shape
    i0, i1 = max(0, -r0 // k), min(size, -(-(rows - r0) // k))
    j0, j1 = max(0, -c0 // k), min(size, -(-(cols - c0) // k))
    image = np.full((size, size), UNKNOWN_GREY, dtype=np.uint8)
    if i1 <= i0 or j1 <= j0:
        return RenderedMap(image, transform)
    top, left = r0 + i0 * k, c0 + j0 * k
    states = np.full(((i1 - i0) * k, (j1 - j0) * k), UNKNOWN, dtype=np.int8)
    sr0, sc0, sr1, sc1 = max(top, 0), max(left, 0), min(top + states.shape[0], rows), min(left + states.shape[1], cols)
    states[sr0 - top : sr1 - top, sc0 - left : sc1 - left] = known.data[sr0:sr1, sc0:sc1]
    grey = cv2.LUT(states.view(np.uint8), _GREY_OF_STATE)
    if k > 1:
        # The minimum over each block (an erosion sampled at block centres) is 0 exactly where it holds a wall.
        darkest = cv2.erode(grey, np.ones((k, k), np.uint8), borderType=cv2.BORDER_REPLICATE)[k // 2 :: k, k // 2 :: k]
        grey = cv2.resize(grey, (j1 - j0, i1 - i0), interpolation=cv2.INTER_AREA)
        grey[darkest == OCCUPIED_GREY] = OCCUPIED_GREY
    image[i0:i1, j0:j1] = grey
    return RenderedMap(image, transform)
