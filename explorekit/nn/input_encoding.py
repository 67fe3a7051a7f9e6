"""How a grey map image becomes the classifier's three input channels.

``grey``: the grey value copied to the three channels, the convention of ImageNet-pretrained
networks (and of the published classifier).

``frontier``: channel 0 the grey value, channel 1 the frontier pixels (free with an unknown pixel
among its 8 neighbours), channel 2 the occupied pixels. Whether a map is complete turns on its
frontiers: on the held-out KTH snapshots of the data set (128 px, ``walls``), the frontier pixel count
alone separates `explored` from `not-explored` with ROC AUC 0.988, while B1 models trained from
scratch on the grey copies reached 0.60–0.80. The mask hands the network that evidence in its
first layer; it still has to learn which frontiers lead into unexplored rooms (the procedural
training buildings have windows, whose streaks end in frontiers outside).

``long_frontier``: as ``frontier``, but channel 1 keeps only the frontier pixels in 8-connected runs of
at least 1/32 of the image side (8 px at 256 px). A complete real SLAM map, downscaled, has a
ragged border of short frontier runs where its walls have pinholes; an opening into an unexplored
room or corridor makes a long run. On the three real runs in ``shared/maps/real_sequences`` the
``frontier``-trained stage 10 orders the snapshots better when its frontier channel drops the short runs
(Spearman ρ 0.77 / 0.74 / 0.88 → 0.83 / 0.84 / 0.96 at 1/32 of the side, 0.82 / 0.91 / 0.95 at 1/16),
before any training on that channel; on the published val maps it loses less at 1/32 (accuracy 0.949 →
0.934, at 1/16 0.884). Stage 10 trained on with it at 1/32 (stage 12b of ``training/MODEL_CARD.md``)
reads the published val maps better, but fires T̄ before A_90 in twice as many of the paper's campaign
runs, probably because a doorway of a large map is a short run too.

Both work on any input size and on a batch at once, on the device of the batch.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch

from explorekit.nn.render import FREE_GREY, OCCUPIED_GREY, UNKNOWN_GREY

ENCODINGS: tuple[str, ...] = ("grey", "frontier", "long_frontier")
LONG_FRONTIER_SIDE_FRACTION = 1 / 32  # long_frontier: the shortest frontier run kept, share of the image side
# A downscaled pixel mixes the cells it covers: at least ~70% free reads as free, and anything between
# that and a wall-darkened unknown pixel as unknown. Walls stay near 0 (``render.shrink`` with keep_walls).
FREE_MIN = FREE_GREY - 14
UNKNOWN_MIN = UNKNOWN_GREY - 25
OCCUPIED_MAX = OCCUPIED_GREY + 100


def encode(grey: torch.Tensor, encoding: str) -> torch.Tensor:
    """Grey uint8 maps ``[N, H, W]`` → float channels ``[N, 3, H, W]`` in [0, 1], before normalisation."""
    if encoding not in ENCODINGS:
        raise ValueError(f"input encoding {encoding!r} is not one of {ENCODINGS}")
    value = grey.to(torch.float32).div(255.0).unsqueeze(1)
    if encoding == "grey":
        return value.expand(-1, 3, -1, -1)
    free = grey >= FREE_MIN
    unknown = (grey >= UNKNOWN_MIN) & ~free
    near_unknown = torch.nn.functional.max_pool2d(unknown.unsqueeze(1).to(torch.float32), 3, stride=1, padding=1) > 0
    frontier = free.unsqueeze(1) & near_unknown
    if encoding == "long_frontier":
        frontier = long_runs(frontier, max(1, round(grey.shape[-1] * LONG_FRONTIER_SIDE_FRACTION)))
    occupied = (grey <= OCCUPIED_MAX).unsqueeze(1)
    return torch.cat([value, frontier.to(torch.float32), occupied.to(torch.float32)], dim=1)


def long_runs(mask: torch.Tensor, min_pixels: int) -> torch.Tensor:
    """The pixels of a boolean mask ``[N, 1, H, W]`` that lie in 8-connected runs of at least ``min_pixels``."""
    planes = mask[:, 0].to("cpu", torch.uint8).numpy()
    kept = np.empty(planes.shape, dtype=bool)
    for i, plane in enumerate(planes):
        _, runs, stats, _ = cv2.connectedComponentsWithStats(plane, connectivity=8)
        long = stats[:, cv2.CC_STAT_AREA] >= min_pixels
        long[0] = False
        kept[i] = long[runs]
    return torch.from_numpy(kept).unsqueeze(1).to(mask.device)
