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

Both work on any input size and on a batch at once, on the device of the batch.
"""

from __future__ import annotations

import torch

from explorekit.nn.render import FREE_GREY, OCCUPIED_GREY, UNKNOWN_GREY

ENCODINGS: tuple[str, ...] = ("grey", "frontier")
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
    occupied = (grey <= OCCUPIED_MAX).unsqueeze(1)
    return torch.cat([value, frontier.to(torch.float32), occupied.to(torch.float32)], dim=1)
