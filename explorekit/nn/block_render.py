"""A map image made by whole blocks of cells: the cheap rendering of a learned policy's observation.

``render_grid`` resizes a crop of arbitrary side to the image size (through the published 500 px
image for ``walls``): 5 ms per decision on the final map of a 65 × 86 m floor, on one OpenCV
thread of this project's 2-core CPU, against 0.8 ms here. A policy needs a map image it can read, not the termination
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
from explorekit.nn.render import FREE_GREY, OCCUPIED_GREY, UNKNOWN_GREY, RenderedMap, fit_transform

# Cell state (int8 read as uint8: −1 → 255) → grey level; any other value reads as unknown.
_GREY_OF_STATE = np.full(256, UNKNOWN_GREY, dtype=np.uint8)
_GREY_OF_STATE[np.uint8(FREE)] = FREE_GREY
_GREY_OF_STATE[np.uint8(OCCUPIED)] = OCCUPIED_GREY


def block_frame(known: OccupancyGrid, size: int, margin_m: float) -> ImageTransform:
    """``render_grid``'s frame of ``known`` (known box grown by ``margin_m``, centred square) grown to
    ``size`` · k cells, k the fewest whole cells per pixel that hold it."""
    frame = fit_transform(known, size, margin_m)
    side = round(size / frame.scale)
    k = max(1, math.ceil(side / size))
    grow = k * size - side
    return ImageTransform(frame.row_offset - grow // 2, frame.col_offset - grow // 2, 1.0 / k, (size, size))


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
