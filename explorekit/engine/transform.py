"""The affine map between grid cells and image pixels, kept with every rendered image.

A rendered map image is the grid cropped, padded and scaled; ``ImageTransform`` remembers how,
so a frontier centroid projects to the pixel that shows it and a pixel projects back to its cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ImageTransform:
    """pixel = (cell − cell_offset) · scale, per axis; the image is ``size`` × ``size`` (rows × cols).

    ``row_offset`` and ``col_offset`` are the (possibly negative, fractional) grid coordinates of the
    image's top-left corner; ``scale`` is pixels per cell.
    """

    row_offset: float
    col_offset: float
    scale: float
    size: tuple[int, int]

    @classmethod
    def identity(cls, shape: tuple[int, int]) -> ImageTransform:
        """The transform of an image that is the grid itself, pixel for cell."""
        return cls(0.0, 0.0, 1.0, (int(shape[0]), int(shape[1])))

    def cell_to_pixel(self, row: float, col: float) -> tuple[int, int]:
        """The pixel (row, col) that contains the centre of grid cell (row, col); may lie outside the image."""
        pr = math.floor((row + 0.5 - self.row_offset) * self.scale)
        pc = math.floor((col + 0.5 - self.col_offset) * self.scale)
        return pr, pc

    def cells_to_pixels(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``cell_to_pixel`` of arrays of cell rows and columns (int64; may lie outside the image)."""
        prow = np.floor((np.asarray(rows) + 0.5 - self.row_offset) * self.scale).astype(np.int64)
        pcol = np.floor((np.asarray(cols) + 0.5 - self.col_offset) * self.scale).astype(np.int64)
        return prow, pcol

    def pixel_to_cell(self, prow: float, pcol: float) -> tuple[int, int]:
        """The grid cell under the centre of pixel (prow, pcol)."""
        row = math.floor((prow + 0.5) / self.scale + self.row_offset)
        col = math.floor((pcol + 0.5) / self.scale + self.col_offset)
        return row, col

    def contains_pixel(self, prow: int, pcol: int) -> bool:
        return 0 <= prow < self.size[0] and 0 <= pcol < self.size[1]
