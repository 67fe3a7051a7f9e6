"""A tiny saved policy for the tests: NF written as a policy (each slot scored by minus its path distance)."""

from __future__ import annotations

from pathlib import Path

import torch

from explorekit.frontier_observation import ObservationSettings
from explorekit.policy_file import save_policy


class Nearest(torch.nn.Module):
    """Scores each slot by minus its path distance, the ``dist_m`` feature."""

    def forward(self, image: torch.Tensor, frontiers: torch.Tensor, mask: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        return -frontiers[:, :, 1]


def save_nearest(path: Path) -> Path:
    """``Nearest`` saved as a policy file that reads the frontier features alone."""
    return save_policy(Nearest(), path, ObservationSettings(include_map=False))
