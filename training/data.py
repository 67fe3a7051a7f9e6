"""The generated data set in memory: manifest rows, images at the model input size, labels and augmentation.

Images are read once through ``explorekit.nn.render.load_map_image`` (the loader inference uses for
images from disk) and kept as uint8, so an epoch costs no decoding. Augmentation draws one of the
eight 90° rotations and flips (and optionally a zoom-out) per image from a generator seeded by the training step, so a resumed
run sees the same batches.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from explorekit.nn.model import CLASS_NAMES
from explorekit.nn.render import (
    UNKNOWN_GREY,
    MapImageError,
    frame_map_image,
    frame_options,
    read_map_image,
    sample_in_frame,
    shrink,
    snap_levels,
)
from training.artefacts import draw_artefacts
from training.labels import LabelRule, rule_from_mapping


class DatasetError(ValueError):
    """A data set folder or manifest that cannot be trained on; says what is missing."""


@dataclass(frozen=True)
class SplitData:
    """One split: images (N, S, S) uint8, labels (N,) with 1 = explored, and the manifest rows.

    ``heat`` (N, S, S) uint8, when loaded: a reference saliency map of each image in the image's frame
    (0–255; all zero where the manifest names none), the target of ``training.train saliency_weight``.
    """

    name: str
    images: np.ndarray
    labels: np.ndarray
    rows: list[dict[str, str]]
    heat: np.ndarray | None = None

    def counts(self) -> dict[str, int]:
        return {CLASS_NAMES[k]: int(np.sum(self.labels == k)) for k in range(len(CLASS_NAMES))}


def read_manifest(dataset: Path) -> list[dict[str, str]]:
    """The rows of ``<dataset>/manifest.csv``; a clear error when the data set is missing or empty."""
    manifest = dataset / "manifest.csv"
    if not manifest.is_file():
        raise DatasetError(f"data set {dataset} has no manifest.csv; generate one with `python -m training.generate dataset_dir={dataset}`")
    with manifest.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        raise DatasetError(f"data set {dataset}: manifest.csv lists no image")
    return rows


def generation_config(dataset: Path) -> dict[str, Any]:
    """The generation config saved beside the data set (label rule, rendering), or {} when absent."""
    path = dataset / "generate_config.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def label_rule(dataset: Path) -> LabelRule | None:
    """The label rule a data set's snapshots were labelled by (its ``generate_config.json``), or None when it names none."""
    labels = generation_config(dataset).get("labels")
    return None if labels is None else rule_from_mapping(dict(labels))


def load_split(dataset: Path, rows: list[dict[str, str]], split: str, size: int, max_images: int | None = None,
               interpolation: str = "levels", margin_fraction: float = 0.1, workers: int = 1, heat: bool = False,
               speck_fraction: float = 0.0, missing_heat_max_fraction: float | None = None) -> SplitData:
    """The images of ``split`` framed at ``size`` × ``size`` (``render.frame_map_image``); at most ``max_images`` (evenly spaced).

    With ``heat``, each row's ``saliency`` image (a heat map over the whole map image, any size) is
    resized to the map image and drawn into the same frame; with ``missing_heat_max_fraction`` too, a row
    without one that misses at most that share of its final free cells takes its ``missing`` map instead
    (``training.missing_maps``). ``workers`` threads decode in parallel
    (OpenCV releases the GIL): a GPU machine's cores read a data set of 500 px PNGs in seconds.
    """
    chosen = [r for r in rows if r["split"] == split]
    if max_images is not None and len(chosen) > max_images:
        chosen = [chosen[i] for i in np.linspace(0, len(chosen) - 1, max_images).astype(int)]
    images = np.zeros((len(chosen), size, size), dtype=np.uint8)
    heats = np.zeros((len(chosen), size, size), dtype=np.uint8) if heat else None

    def read(i: int) -> None:
        grey = read_map_image(dataset / chosen[i]["path"])
        framed = frame_map_image(grey, size, margin_fraction, interpolation, speck_fraction)  # type: ignore[arg-type]
        images[i] = framed.image
        if heats is not None and (reference := reference_heat(chosen[i], missing_heat_max_fraction)):
            source = cv2.resize(read_map_image(dataset / reference), grey.shape[::-1], interpolation=cv2.INTER_LINEAR)
            heats[i] = sample_in_frame(source, framed.transform, 0)

    try:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            list(pool.map(read, range(len(chosen))))
    except MapImageError as error:
        raise DatasetError(f"data set {dataset}, split {split}: {error}") from None
    labels = np.array([CLASS_NAMES.index(r["label"]) for r in chosen], dtype=np.int64)
    return SplitData(split, images, labels, chosen, heats)


def reference_heat(row: Mapping[str, str], missing_heat_max_fraction: float | None = None) -> str | None:
    """The image a row's CAM is trained towards: its ``saliency`` heat, else (with ``missing_heat_max_fraction``)
    its ``missing`` map when it misses at most that share of its final free cells; None when it has neither."""
    if row.get("saliency"):
        return row["saliency"]
    if missing_heat_max_fraction is not None and row.get("missing") and float(row["missing_fraction"]) <= missing_heat_max_fraction:
        return row["missing"]
    return None


def load_framed_split(dataset: Path, rows: list[dict[str, str]], split: str, size: int, render: Mapping[str, Any],
                      max_images: int | None = None, workers: int = 1, heat: bool = False,
                      missing_heat_max_fraction: float | None = None) -> SplitData:
    """``load_split`` with the maps framed as a checkpoint's ``render`` options say (its metadata, or ``training.train``'s config).

    One reading of those options for training, refit and recalibration, so a new option reaches all
    three, read as ``Classifier.frame`` reads them (``render.frame_options``); callers refuse a checkpoint
    that names no ``margin_fraction``.
    """
    options = frame_options(render)
    return load_split(dataset, rows, split, size, max_images, options["interpolation"], options["margin_fraction"],
                      workers, heat, options["speck_fraction"], missing_heat_max_fraction)


def augment(images: np.ndarray, rng: np.random.Generator, zoom_probability: float = 0.0,
            zoom_range: tuple[float, float] = (1.0, 1.0), keep_walls: bool = False, levels: bool = False,
            heat: np.ndarray | None = None, artefact_probability: float = 0.0,
            artefact_rays: str = "single", zoom_thin_walls: float = 0.0) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Each image turned by a random multiple of 90° and flipped with probability ½ (the dihedral group).

    With ``zoom_probability`` the image is also shrunk by a factor drawn from ``zoom_range`` and put
    at a random place on an unknown (205) canvas. The render scales every map to fill the image, so
    how much of the image a map fills says how large the known part is; zooming out breaks that cue,
    which otherwise tells buildings apart rather than explored maps from unexplored ones. With
    ``levels`` the shrunk image is snapped back to the three grey levels, like the model inputs.
    With ``zoom_thin_walls`` a shrunk image is averaged without ``keep_walls``, so its walls thin
    and break as in the published images of large maps; the same map must read the same drawn either way.
    ``heat`` (aligned with ``images``) gets the same turns, flips and zoom and is returned beside them;
    the random draws do not depend on it. With ``artefact_probability`` the image then gets the specks
    and free rays (style ``artefact_rays``) of a real SLAM map (``training.artefacts``); its heat is left as it is.
    """
    out = np.empty_like(images)
    heat_out = None if heat is None else np.empty_like(heat)
    size = images.shape[1]
    for i, image in enumerate(images):
        turns, flip = int(rng.integers(4)), rng.random() < 0.5
        layers = [image] if heat is None else [image, heat[i]]
        layers = [np.rot90(layer, turns) for layer in layers]
        layers = [layer[:, ::-1] if flip else layer for layer in layers]
        if rng.random() < zoom_probability:
            side = max(8, int(round(size * rng.uniform(*zoom_range))))
            top, left = (int(rng.integers(size - side + 1)) for _ in range(2))
            # drawn only when asked for, so recipes without the option keep their random stream
            thin = zoom_thin_walls > 0 and rng.random() < zoom_thin_walls
            small = shrink(np.ascontiguousarray(layers[0]), (side, side), keep_walls and not thin)
            canvas = np.full_like(layers[0], UNKNOWN_GREY)
            canvas[top : top + side, left : left + side] = snap_levels(small) if levels else small
            zoomed = [canvas]
            if heat is not None:
                heat_canvas = np.zeros_like(layers[1])
                heat_canvas[top : top + side, left : left + side] = cv2.resize(np.ascontiguousarray(layers[1]), (side, side),
                                                                               interpolation=cv2.INTER_AREA)
                zoomed.append(heat_canvas)
            layers = zoomed
        if artefact_probability > 0 and rng.random() < artefact_probability:
            layers[0] = draw_artefacts(np.ascontiguousarray(layers[0]), rng, artefact_rays)
        out[i] = layers[0]
        if heat_out is not None:
            heat_out[i] = layers[1]
    return out if heat_out is None else (out, heat_out)
