"""Shared helpers for the classifier/saliency tests: a bundled map as a grid, and test checkpoints.

The checkpoints are freshly initialised EfficientNet-B1s (never trained, never downloaded); their
outputs exercise the code paths and are not results. A head bias forces the verdict when a test
needs P(explored) high or low.
"""

from __future__ import annotations

import functools
from pathlib import Path

import cv2
import numpy as np

from explorekit.engine.grid import CellState, OccupancyGrid
from explorekit.nn.render import render_grid

REPO = Path(__file__).resolve().parents[1]
# The real robot runs beside the repository (never trained on).
REAL_RUNS = REPO.parent / "shared" / "maps" / "real_sequences"
KTH_MAP = REPO / "plugins" / "explorekit_maps" / "data" / "kth" / "50052750.png"
KTH_RESOLUTION_M = 0.1


def kth_grid() -> OccupancyGrid:
    """The fully known KTH floor plan 50052750 (254 → free, 0 → occupied, anything else unknown)."""
    image = cv2.imread(str(KTH_MAP), cv2.IMREAD_GRAYSCALE)
    assert image is not None, f"bundled map {KTH_MAP} is missing"
    data = np.full(image.shape, CellState.UNKNOWN, dtype=np.int8)
    data[image == 254] = CellState.FREE
    data[image == 0] = CellState.OCCUPIED
    return OccupancyGrid(data, KTH_RESOLUTION_M)


def partially_known(grid: OccupancyGrid, radius_m: float = 12.0, centre: tuple[int, int] | None = None) -> OccupancyGrid:
    """``grid`` seen only within ``radius_m`` of a free cell (default: the free cell nearest the middle)."""
    if centre is None:
        free = np.argwhere(grid.free)
        middle = np.array(grid.shape) / 2
        centre = tuple(free[np.argmin(((free - middle) ** 2).sum(axis=1))])
    rows, cols = np.indices(grid.shape)
    inside = (rows - centre[0]) ** 2 + (cols - centre[1]) ** 2 <= (radius_m / grid.resolution_m) ** 2
    return grid.with_data(np.where(inside, grid.data, np.int8(CellState.UNKNOWN)).astype(np.int8))


@functools.cache
def calibrated_state_dict(input_size: int, seed: int = 0) -> dict:
    """A seeded fresh B1 with BatchNorm statistics from two rendered map images (once per process)."""
    import torch

    from explorekit.nn.model import CheckpointMetadata, Classifier, build_model, calibrate_batch_norm

    torch.manual_seed(seed)
    model = build_model()
    grid = kth_grid()
    images = [render_grid(partially_known(grid, radius_m=r), input_size).image for r in (8.0, 40.0)]
    batch = torch.cat([Classifier(model, CheckpointMetadata(input_size=input_size), "").preprocess(i) for i in images])
    return calibrate_batch_norm(model, batch).state_dict()


def make_checkpoint(
    path: Path,
    input_size: int = 128,
    head_bias: tuple[float, float] | None = None,
    seed: int = 0,
    head_weight_scale: float = 1.0,
) -> Path:
    """Save a freshly initialised B1 (BatchNorm statistics calibrated) checkpoint.

    ``head_bias`` = (not-explored, explored) logit biases, to force the verdict. An untrained head
    gave a logit difference of about 1700 on a 15 m view of kth_50052750 (pooled features up to 250);
    ``head_weight_scale`` < 1 shrinks them so that a bias decides, leaving the CAM's shape unchanged
    (CAMs are normalised per image).
    """
    import torch

    from explorekit.nn.model import CheckpointMetadata, build_model, save_checkpoint

    model = build_model()
    model.load_state_dict(calibrated_state_dict(input_size, seed))
    with torch.no_grad():
        model.classifier[-1].weight.mul_(head_weight_scale)
        if head_bias is not None:
            model.classifier[-1].bias.copy_(torch.tensor(head_bias))
    metadata = CheckpointMetadata(
        input_size=input_size,
        label_rule_version="test-untrained",
        training_data={"note": "freshly initialised for tests; not trained"},
        metrics={},
    )
    return save_checkpoint(path, model, metadata)
