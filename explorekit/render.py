"""Known grid ⇄ classifier image, in the convention of the published termination data set.

A map image is grey uint8: unknown 205, free 254, occupied 0 (what ROS ``map_saver`` writes).
It is built as the published images were: crop the grid to the bounding box of its known cells
plus a 10 m margin (unknown where it leaves the grid), pad with unknown to a centred square, and resize that
square to ``size`` × ``size``. The returned ``ImageTransform`` records the crop, pad and scale, so
a grid cell projects to the pixel that shows it and a pixel back to its cell.

Images made by other tools enter through ``load_map_image``, which checks their mode and brings
them to the model input by the same pad-and-resize.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import Literal, NamedTuple

import cv2
import numpy as np

from explorekit.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from explorekit.transform import ImageTransform

UNKNOWN_GREY = 205
FREE_GREY = 254
OCCUPIED_GREY = 0
DEFAULT_SIZE = 500
DEFAULT_MARGIN_M = 10.0

WALL_LEVEL = 200  # darker than any mixture of free and unknown (≥ 205): such a pixel holds a wall
Interpolation = Literal["nearest", "area", "walls"]


class MapImageError(ValueError):
    """An image that cannot be used as a map image: unreadable, of the wrong mode, or not grey."""


class RenderedMap(NamedTuple):
    """A rendered map image and the grid → image transform that produced it."""

    image: np.ndarray
    transform: ImageTransform


def grid_to_grey(data: np.ndarray) -> np.ndarray:
    """Cell values (−1/0/100) → grey levels (205/254/0); any other value counts as unknown."""
    grey = np.full(data.shape, UNKNOWN_GREY, dtype=np.uint8)
    grey[data == FREE] = FREE_GREY
    grey[data == OCCUPIED] = OCCUPIED_GREY
    return grey


def fit_transform(known: OccupancyGrid, size: int = DEFAULT_SIZE, margin_m: float = DEFAULT_MARGIN_M) -> ImageTransform:
    """The crop → centred square pad → resize transform of ``known`` into a ``size`` × ``size`` image.

    The crop is the bounding box of the known cells grown by ``margin_m`` on every side; the part of
    it beyond the grid is unknown. So the image depends only on the known cells, never on how much
    unknown border the map file happens to have: a floor plan cropped tight to its walls looks like any
    other map (clipping the margin to the grid once gave the classifier a map touching the image edge).
    A grid with no known cell is rendered whole.
    """
    _check_size(size)
    if not (margin_m >= 0 and math.isfinite(margin_m)):
        raise ValueError(f"render margin_m={margin_m} must be finite and >= 0")
    rows, cols = np.nonzero(known.data != UNKNOWN)
    height, width = known.shape
    if rows.size == 0:
        r0, r1, c0, c1 = 0, height, 0, width
    else:
        margin = int(round(margin_m / known.resolution_m))
        r0, r1 = int(rows.min()) - margin, int(rows.max()) + 1 + margin
        c0, c1 = int(cols.min()) - margin, int(cols.max()) + 1 + margin
    side = max(r1 - r0, c1 - c0)
    top = (side - (r1 - r0)) // 2
    left = (side - (c1 - c0)) // 2
    return ImageTransform(float(r0 - top), float(c0 - left), size / side, (size, size))


def render_in_frame(known: OccupancyGrid, transform: ImageTransform, interpolation: Interpolation = "nearest") -> np.ndarray:
    """Draw ``known`` into the image frame of ``transform``; pixels off the grid are unknown.

    ``nearest`` gives each pixel the cell under its centre (``transform.pixel_to_cell``), so the
    image only holds the three grey levels. ``area`` averages the cells under each pixel when the
    image is smaller than the crop (``cv2.INTER_AREA``), which keeps thin walls visible at 500 px;
    ``walls`` averages too, then draws every pixel that holds a wall black (``shrink``), so walls stay
    walls at the small inputs of CPU-trained models. When the image is larger than the crop both are
    the same as ``nearest``.
    """
    if interpolation not in ("nearest", "area", "walls"):
        raise ValueError(f"render interpolation={interpolation!r} is not one of 'nearest', 'area', 'walls'")
    grey = grid_to_grey(known.data)
    if interpolation in ("area", "walls") and transform.scale < 1.0:
        return _render_area(grey, transform, keep_walls=interpolation == "walls")
    n_rows, n_cols = transform.size
    rows = np.floor((np.arange(n_rows) + 0.5) / transform.scale + transform.row_offset).astype(np.int64)
    cols = np.floor((np.arange(n_cols) + 0.5) / transform.scale + transform.col_offset).astype(np.int64)
    padded = np.pad(grey, 1, constant_values=UNKNOWN_GREY)
    rows = np.clip(rows + 1, 0, padded.shape[0] - 1)
    cols = np.clip(cols + 1, 0, padded.shape[1] - 1)
    return padded[np.ix_(rows, cols)]


def shrink(image: np.ndarray, size: tuple[int, int], keep_walls: bool) -> np.ndarray:
    """Downscale a grey map image to ``size`` (rows, cols) by area averaging.

    With ``keep_walls`` every output pixel whose source block holds a pixel darker than
    ``WALL_LEVEL`` is drawn occupied (0). Plain averaging turns a 10 cm wall inside a 0.8 m pixel into
    a light grey close to unknown (205), so at 128 px a wall and a frontier look alike; this keeps
    the difference that decides whether a map is explored.
    """
    out = cv2.resize(image, (size[1], size[0]), interpolation=cv2.INTER_AREA)
    if keep_walls:
        dark = cv2.resize((image < WALL_LEVEL).astype(np.float32), (size[1], size[0]), interpolation=cv2.INTER_AREA) > 0
        out[dark] = OCCUPIED_GREY
    return out


def _render_area(grey: np.ndarray, transform: ImageTransform, keep_walls: bool) -> np.ndarray:
    side = int(round(transform.size[0] / transform.scale))
    r0, c0 = int(round(transform.row_offset)), int(round(transform.col_offset))
    square = np.full((side, side), UNKNOWN_GREY, dtype=np.uint8)
    src_r0, src_c0 = max(r0, 0), max(c0, 0)
    src_r1, src_c1 = min(r0 + side, grey.shape[0]), min(c0 + side, grey.shape[1])
    if src_r1 > src_r0 and src_c1 > src_c0:
        square[src_r0 - r0 : src_r1 - r0, src_c0 - c0 : src_c1 - c0] = grey[src_r0:src_r1, src_c0:src_c1]
    return shrink(square, transform.size, keep_walls)


def render_grid(
    known: OccupancyGrid,
    size: int = DEFAULT_SIZE,
    margin_m: float = DEFAULT_MARGIN_M,
    interpolation: Interpolation = "nearest",
) -> RenderedMap:
    """The classifier image of ``known`` (``size`` × ``size`` uint8) and its grid → image transform.

    ``walls`` below 500 px draws the published 500 px image first (``area``) and shrinks it, which
    is how the training images of such a model are made from the stored 500 px snapshots.
    """
    transform = fit_transform(known, size, margin_m)
    if interpolation == "walls" and size < DEFAULT_SIZE:
        published = render_in_frame(known, fit_transform(known, DEFAULT_SIZE, margin_m), "area")
        return RenderedMap(shrink(published, (size, size), keep_walls=True), transform)
    return RenderedMap(render_in_frame(known, transform, interpolation), transform)


def grid_digest(known: OccupancyGrid) -> str:
    """A short content hash of a grid, to tell whether two results were computed on the same map."""
    digest = hashlib.blake2b(digest_size=16)
    digest.update(np.asarray(known.shape, dtype=np.int64).tobytes())
    digest.update(np.ascontiguousarray(known.data).tobytes())
    return digest.hexdigest()


def load_map_image(path: str | Path, size: int = DEFAULT_SIZE, max_channel_spread: int = 2, keep_walls: bool = False) -> np.ndarray:
    """Read a map image made by another tool and bring it to the ``size`` × ``size`` model input.

    Accepts 8-bit grey, grey+alpha, RGB or RGBA files (PNG, PGM, …) of any size, in the map_saver
    convention (unknown 205, free 254, occupied 0). Colour images must be grey (channels within
    ``max_channel_spread`` levels of each other) and alpha fully opaque. A non-square image is
    padded with unknown to a centred square, then resized as ``render_grid`` does (nearest when
    enlarging, ``shrink`` when shrinking, keeping walls black with ``keep_walls``). Raises
    ``MapImageError`` naming the file otherwise.
    """
    _check_size(size)
    path = Path(path)
    if not path.is_file():
        raise MapImageError(f"map image {path} does not exist or is not a file")
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None or raw.size == 0:
        raise MapImageError(f"map image {path} cannot be read as an image (corrupt or unsupported format)")
    if raw.dtype != np.uint8:
        raise MapImageError(f"map image {path} has {raw.dtype} pixels; an 8-bit (uint8) grey or RGB image is required")
    grey = _to_grey(raw, path, max_channel_spread)
    height, width = grey.shape
    side = max(height, width)
    top, left = (side - height) // 2, (side - width) // 2
    square = np.full((side, side), UNKNOWN_GREY, dtype=np.uint8)
    square[top : top + height, left : left + width] = grey
    if side == size:
        return square
    if side > size:
        return shrink(square, (size, size), keep_walls)
    return cv2.resize(square, (size, size), interpolation=cv2.INTER_NEAREST_EXACT)


def _to_grey(raw: np.ndarray, path: Path, max_channel_spread: int) -> np.ndarray:
    if raw.ndim == 2:
        return raw
    channels = raw.shape[2] if raw.ndim == 3 else 0
    if channels not in (1, 2, 3, 4):
        raise MapImageError(f"map image {path} has shape {raw.shape}; expected a grey or RGB image")
    if channels in (2, 4):
        alpha = raw[..., -1]
        if np.any(alpha != 255):
            raise MapImageError(
                f"map image {path} has {int(np.count_nonzero(alpha != 255))} transparent pixels; "
                "the map convention has no transparency (use 205 for unknown)"
            )
        raw = raw[..., :-1]
    colour = raw.astype(np.int16)
    spread = colour.max(axis=2) - colour.min(axis=2)
    if int(spread.max()) > max_channel_spread:
        raise MapImageError(
            f"map image {path} is a colour image ({int(np.count_nonzero(spread > max_channel_spread))} pixels "
            f"with channels more than {max_channel_spread} levels apart); a grey map is required"
        )
    return np.round(colour.mean(axis=2)).astype(np.uint8)


def _check_size(size: int) -> None:
    if not isinstance(size, (int, np.integer)) or isinstance(size, bool) or not 8 <= size <= 4096:
        raise ValueError(f"render size={size!r} must be an integer in [8, 4096]")
