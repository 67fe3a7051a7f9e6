"""Known grid ⇄ classifier image, in the convention of the published termination data set.

A map image is grey uint8: unknown 205, free 254, occupied 0 (what ROS ``map_saver`` writes).
It is built as the published images were: crop the grid to the bounding box of its known cells
plus a margin (unknown where it leaves the grid), pad with unknown to a centred square, and resize that
square to ``size`` × ``size``. The margin is either fixed in metres (``margin_m``, checkpoints up to
stage 8) or a fraction of the known box's longer side (``margin_fraction``), which an image made by
another tool can be given too, since its metres per pixel are unknown. The returned
``ImageTransform`` records the crop, pad and scale, so a grid cell projects to the pixel that shows
it and a pixel back to its cell.

Images made by other tools enter through ``load_map_image`` → ``frame_map_image``: the published
images (the whole map resized into 500 × 500 inside a wide unknown margin, anti-aliased walls with
every grey level) are snapped to the three states (``snap_levels``), cropped to their known pixels
plus the same fractional margin, and resized like a grid, so the classifier sees them framed as it
sees our own maps.
A checkpoint may also ask for the small unknown pockets inside a map to be drawn free first
(``speck_fraction``, ``explorekit.nn.specks``), for grids and images alike.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, NamedTuple

import cv2
import numpy as np

from explorekit.engine.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from explorekit.engine.transform import ImageTransform
from explorekit.nn.grey_levels import FREE_GREY, OCCUPIED_GREY, UNKNOWN_GREY
from explorekit.nn.specks import fill_specks, speck_limit

DEFAULT_SIZE = 500
DEFAULT_MARGIN_M = 10.0
DEFAULT_MARGIN_FRACTION = 0.1
# the unknown margin of the published images, a share of the whole grid's longer side on every side
PUBLISHED_MARGIN_FRACTION = 0.25

# Grey levels of an external image → states (``snap_levels``). Anti-aliasing mixes walls into the
# pixels around them; anything darker than every free/unknown mixture (< 205) holds a wall: a wall
# covering a fifth of a free pixel (203) stays a wall instead of reading as unknown beside free space,
# which is what a frontier looks like. A bound of 200 drew such pixels unknown, and with them a strip
# of unknown along the thin walls of our 500 px snapshots, like the strip a nearly explored room still
# misses. A free/unknown mixture counts as free from about half free (≥ 230).
EXTERNAL_FREE_MIN = 230
EXTERNAL_OCCUPIED_BELOW = 205
# A known pixel of an external image counts for the crop only with this many known pixels in its 3 × 3
# neighbourhood (itself included): lone pixels of noise do not stretch the frame.
KNOWN_NEIGHBOURS_MIN = 3

# ``shrink``'s wall test on unsnapped images (the ``walls`` render that earlier checkpoints were trained
# on, kept as it was); snapped images are tested against EXTERNAL_OCCUPIED_BELOW.
WALL_LEVEL = 200
Interpolation = Literal["nearest", "area", "walls", "levels"]
INTERPOLATIONS: tuple[str, ...] = ("nearest", "area", "walls", "levels")
# a checkpoint's ``render`` that names no interpolation was drawn with this one, for grids and map images alike
DEFAULT_INTERPOLATION: Interpolation = "nearest"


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


def fit_transform(known: OccupancyGrid, size: int = DEFAULT_SIZE, margin_m: float = DEFAULT_MARGIN_M,
                  margin_fraction: float | None = None) -> ImageTransform:
    """The crop → centred square pad → resize transform of ``known`` into a ``size`` × ``size`` image.

    The crop is the bounding box of the known cells grown on every side by ``margin_m`` metres or,
    when ``margin_fraction`` is given, by that fraction of the box's longer side; the part of it
    beyond the grid is unknown. So the image depends only on the known cells, never on how much
    unknown border the map file happens to have: a floor plan cropped tight to its walls looks like any
    other map (clipping the margin to the grid once gave the classifier a map touching the image edge).
    A grid with no known cell is rendered whole.
    """
    _check_size(size)
    if not (margin_m >= 0 and math.isfinite(margin_m)):
        raise ValueError(f"render margin_m={margin_m} must be finite and >= 0")
    box = _box(known.data != UNKNOWN)
    if box is None:
        return square_frame((0, known.shape[0], 0, known.shape[1]), 0, size)
    margin = _fraction_margin(box, margin_fraction) if margin_fraction is not None else int(round(margin_m / known.resolution_m))
    return square_frame(box, margin, size)


def square_frame(box: tuple[int, int, int, int], margin: int, size: int) -> ImageTransform:
    """The transform of the box (r0, r1, c0, c1) grown by ``margin`` cells, padded to a centred square, into ``size``²."""
    r0, r1, c0, c1 = box[0] - margin, box[1] + margin, box[2] - margin, box[3] + margin
    side = max(r1 - r0, c1 - c0)
    top = (side - (r1 - r0)) // 2
    left = (side - (c1 - c0)) // 2
    return ImageTransform(float(r0 - top), float(c0 - left), size / side, (size, size))


def _box(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return None
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def _fraction_margin(box: tuple[int, int, int, int], margin_fraction: float) -> int:
    if not (0 <= margin_fraction <= 10 and math.isfinite(margin_fraction)):
        raise ValueError(f"render margin_fraction={margin_fraction} must be in [0, 10]")
    return int(round(margin_fraction * max(box[1] - box[0], box[3] - box[2])))


def render_in_frame(known: OccupancyGrid, transform: ImageTransform, interpolation: Interpolation = "nearest",
                    speck_fraction: float = 0.0) -> np.ndarray:
    """Draw ``known`` into the image frame of ``transform``; pixels off the grid are unknown.

    ``nearest`` gives each pixel the cell under its centre (``transform.pixel_to_cell``), so the
    image only holds the three grey levels. ``area`` averages the cells under each pixel when the
    image is smaller than the crop (``cv2.INTER_AREA``), which keeps thin walls visible at 500 px;
    ``walls`` averages too, then draws every pixel that holds a wall black (``shrink``), so walls stay
    walls at the small inputs of CPU-trained models; ``levels`` is ``walls`` snapped back to the three
    grey levels (``snap_levels``), the model input an external image is brought to as well. When the
    image is larger than the crop all are the same as ``nearest``. Unknown pockets of at most
    ``speck_fraction`` of the framed square are drawn free (``explorekit.nn.specks``): in the cells
    before the resize, and in the image after it.
    """
    _check_interpolation(interpolation)
    if _shrinks(transform, interpolation):
        # Only the cells inside the frame are drawn: turned to grey after the crop, not before.
        return _draw_square(grid_to_grey(_square(known.data, transform, UNKNOWN)), transform, interpolation, speck_fraction)
    return _draw(grid_to_grey(known.data), transform, interpolation, speck_fraction)


def _draw(grey: np.ndarray, transform: ImageTransform, interpolation: str, speck_fraction: float = 0.0) -> np.ndarray:
    """The grey source image (cells or pixels) drawn into the frame of ``transform``, as ``render_in_frame`` draws a grid."""
    if _shrinks(transform, interpolation):
        return _draw_square(_square(grey, transform, UNKNOWN_GREY), transform, interpolation, speck_fraction)
    source = fill_specks(grey, speck_limit(transform.size[0] / transform.scale, speck_fraction))
    return _fill_drawn(sample_in_frame(source, transform, UNKNOWN_GREY), speck_fraction)


def _shrinks(transform: ImageTransform, interpolation: str) -> bool:
    return interpolation != "nearest" and transform.scale < 1.0


def _draw_square(square: np.ndarray, transform: ImageTransform, interpolation: str, speck_fraction: float) -> np.ndarray:
    """The framed square of grey source cells, its pockets filled, shrunk to the image (and snapped for ``levels``)."""
    out = shrink(fill_specks(square, speck_limit(square.shape[0], speck_fraction)), transform.size,
                 keep_walls=interpolation in ("walls", "levels"))
    return _fill_drawn(snap_levels(out) if interpolation == "levels" else out, speck_fraction)


def _fill_drawn(image: np.ndarray, speck_fraction: float) -> np.ndarray:
    """The drawn image with its pockets free again: shrinking merges specks and the gaps between rays into new ones."""
    return fill_specks(image, speck_limit(image.shape[0], speck_fraction))


def known_pixels(known: OccupancyGrid, transform: ImageTransform) -> np.ndarray:
    """Which pixels of the image frame ``transform`` show a known cell (the cell under each pixel centre)."""
    return sample_in_frame(known.data, transform, UNKNOWN) != UNKNOWN


def sample_in_frame(values: np.ndarray, transform: ImageTransform, outside: float) -> np.ndarray:
    """The value of the cell under each pixel centre of ``transform``'s image; ``outside`` off the grid.

    Any per-cell array goes: grey levels, cell states, or a heat map aligned with a map image.
    """
    n_rows, n_cols = transform.size
    rows = np.floor((np.arange(n_rows) + 0.5) / transform.scale + transform.row_offset).astype(np.int64)
    cols = np.floor((np.arange(n_cols) + 0.5) / transform.scale + transform.col_offset).astype(np.int64)
    out = values[np.ix_(np.clip(rows, 0, values.shape[0] - 1), np.clip(cols, 0, values.shape[1] - 1))]
    out[(rows < 0) | (rows >= values.shape[0]), :] = outside
    out[:, (cols < 0) | (cols >= values.shape[1])] = outside
    return out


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


def _square(values: np.ndarray, transform: ImageTransform, fill: int) -> np.ndarray:
    """The square of source cells (or pixels) that ``transform`` frames, ``fill`` beyond the source."""
    side = int(round(transform.size[0] / transform.scale))
    r0, c0 = int(round(transform.row_offset)), int(round(transform.col_offset))
    square = np.full((side, side), fill, dtype=values.dtype)
    src_r0, src_c0 = max(r0, 0), max(c0, 0)
    src_r1, src_c1 = min(r0 + side, values.shape[0]), min(c0 + side, values.shape[1])
    if src_r1 > src_r0 and src_c1 > src_c0:
        square[src_r0 - r0 : src_r1 - r0, src_c0 - c0 : src_c1 - c0] = values[src_r0:src_r1, src_c0:src_c1]
    return square


def render_grid(
    known: OccupancyGrid,
    size: int = DEFAULT_SIZE,
    margin_m: float = DEFAULT_MARGIN_M,
    interpolation: Interpolation = "nearest",
    margin_fraction: float | None = None,
    speck_fraction: float = 0.0,
) -> RenderedMap:
    """The classifier image of ``known`` (``size`` × ``size`` uint8) and its grid → image transform.

    ``walls`` below 500 px draws the published 500 px image first (``area``) and shrinks it, which
    is how the training images of such a model are made from the stored 500 px snapshots.
    ``margin_fraction`` (when given) replaces ``margin_m``: see ``fit_transform``. ``speck_fraction``:
    see ``render_in_frame``.
    """
    _check_interpolation(interpolation)
    transform = fit_transform(known, size, margin_m, margin_fraction)
    if interpolation == "walls" and size < DEFAULT_SIZE:
        published = render_in_frame(known, fit_transform(known, DEFAULT_SIZE, margin_m), "area", speck_fraction)
        return RenderedMap(_fill_drawn(shrink(published, (size, size), keep_walls=True), speck_fraction), transform)
    return RenderedMap(render_in_frame(known, transform, interpolation, speck_fraction), transform)


def grid_digest(known: OccupancyGrid) -> str:
    """A short content hash of a grid, to tell whether two results were computed on the same map."""
    digest = hashlib.blake2b(digest_size=16)
    digest.update(np.asarray(known.shape, dtype=np.int64).tobytes())
    digest.update(np.ascontiguousarray(known.data).tobytes())
    return digest.hexdigest()


def render_options(options: dict[str, Any]) -> dict[str, Any]:
    """A checkpoint's ``render`` metadata as keyword arguments of ``render_grid`` (``margin_fraction`` wins over ``margin_m``)."""
    fraction = options.get("margin_fraction")
    return {"margin_m": float(options.get("margin_m", DEFAULT_MARGIN_M)),
            "margin_fraction": None if fraction is None else float(fraction),
            "interpolation": str(options.get("interpolation", DEFAULT_INTERPOLATION)),
            "speck_fraction": float(options.get("speck_fraction", 0.0))}


def frame_options(options: Mapping[str, Any]) -> dict[str, Any]:
    """A checkpoint's ``render`` metadata as keyword arguments of ``frame_map_image``, defaults filled in: the one
    reading of it for map images, at inference and in training alike."""
    return {"margin_fraction": float(options.get("margin_fraction", DEFAULT_MARGIN_FRACTION)),
            "interpolation": str(options.get("interpolation", DEFAULT_INTERPOLATION)),
            "speck_fraction": float(options.get("speck_fraction", 0.0))}


def snap_levels(grey: np.ndarray) -> np.ndarray:
    """Any grey image → the three map levels: ≥ ``EXTERNAL_FREE_MIN`` free, < ``EXTERNAL_OCCUPIED_BELOW`` occupied, else unknown."""
    out = np.full(grey.shape, UNKNOWN_GREY, dtype=np.uint8)
    out[grey >= EXTERNAL_FREE_MIN] = FREE_GREY
    out[grey < EXTERNAL_OCCUPIED_BELOW] = OCCUPIED_GREY
    return out


def known_box(levels: np.ndarray) -> tuple[int, int, int, int] | None:
    """The bounding box (r0, r1, c0, c1) of the known pixels of a snapped image, lone pixels left out; None if there are none."""
    known = (levels != UNKNOWN_GREY).astype(np.uint8)
    neighbours = cv2.boxFilter(known, cv2.CV_16U, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
    return _box((known > 0) & (neighbours >= KNOWN_NEIGHBOURS_MIN))


def frame_map_image(grey: np.ndarray, size: int = DEFAULT_SIZE, margin_fraction: float = DEFAULT_MARGIN_FRACTION,
                    interpolation: Interpolation = "levels", speck_fraction: float = 0.0) -> RenderedMap:
    """An external grey map image framed like our renders: the model input and its source-pixel → input transform.

    Snaps the grey levels (``snap_levels``), crops to the known pixels (``known_box``) grown by
    ``margin_fraction`` of the box's longer side, pads with unknown to a centred square and resizes
    it to ``size`` as ``render_in_frame`` does with ``interpolation`` and ``speck_fraction``. An image with no known pixel is
    framed whole. The transform's "cells" are the source image's pixels, so a heat map at the model
    input maps back onto the image it came from.
    """
    _check_size(size)
    _check_interpolation(interpolation)
    levels = snap_levels(np.asarray(grey))
    box = known_box(levels)
    if box is None:
        transform = square_frame((0, levels.shape[0], 0, levels.shape[1]), 0, size)
    else:
        transform = square_frame(box, _fraction_margin(box, margin_fraction), size)
    return RenderedMap(_draw(levels, transform, interpolation, speck_fraction), transform)


def read_map_image(path: str | Path, max_channel_spread: int = 2) -> np.ndarray:
    """The grey pixels of a map image file made by another tool, checked.

    Accepts 8-bit grey, grey+alpha, RGB or RGBA files (PNG, PGM, …) of any size, in the map_saver
    convention (unknown 205, free 254, occupied 0, anti-aliased levels in between). Colour images must
    be grey (channels within ``max_channel_spread`` levels of each other) and alpha fully opaque.
    Raises ``MapImageError`` naming the file otherwise.
    """
    path = Path(path)
    if not path.is_file():
        raise MapImageError(f"map image {path} does not exist or is not a file")
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None or raw.size == 0:
        raise MapImageError(f"map image {path} cannot be read as an image (corrupt or unsupported format)")
    if raw.dtype != np.uint8:
        raise MapImageError(f"map image {path} has {raw.dtype} pixels; an 8-bit (uint8) grey or RGB image is required")
    return _to_grey(raw, path, max_channel_spread)


def load_map_image(path: str | Path, size: int = DEFAULT_SIZE, margin_fraction: float = DEFAULT_MARGIN_FRACTION,
                   interpolation: Interpolation = "levels") -> np.ndarray:
    """Read a map image made by another tool (``read_map_image``) and frame it as the model input (``frame_map_image``)."""
    return frame_map_image(read_map_image(path), size, margin_fraction, interpolation).image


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


def _check_interpolation(interpolation: str) -> None:
    if interpolation not in INTERPOLATIONS:
        raise ValueError(f"render interpolation={interpolation!r} is not one of {', '.join(map(repr, INTERPOLATIONS))}")


def _check_size(size: int) -> None:
    if not isinstance(size, (int, np.integer)) or isinstance(size, bool) or not 8 <= size <= 4096:
        raise ValueError(f"render size={size!r} must be an integer in [8, 4096]")


def published_format(known: OccupancyGrid, size: int = DEFAULT_SIZE, margin_fraction: float = PUBLISHED_MARGIN_FRACTION) -> np.ndarray:
    """``known`` as the published data sets store a map: the whole grid (its unknown cells too, not a crop to
    the known ones) in a centred square grown on every side by ``margin_fraction`` of its longer side, all
    unknown beyond the grid, resized to ``size`` × ``size`` by area averaging (``cv2.INTER_AREA``).

    Walls thinner than a pixel come out as every grey level between occupied and free or unknown, and
    break up, as in the published images of large maps; ``frame_map_image`` frames such an image as the
    model input. A grid smaller than the image is drawn with the cell under each pixel centre.
    """
    return _draw(grid_to_grey(known.data), published_frame(known.shape, size, margin_fraction), "area")


def published_frame(shape: tuple[int, int], size: int = DEFAULT_SIZE,
                    margin_fraction: float = PUBLISHED_MARGIN_FRACTION) -> ImageTransform:
    """The grid → image transform of ``published_format`` for a grid of ``shape`` (rows, cols)."""
    _check_size(size)
    whole = (0, shape[0], 0, shape[1])
    return square_frame(whole, _fraction_margin(whole, margin_fraction), size)
