"""The ``none`` provider: no saliency, so S(f) = 0 for every frontier."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from explorekit.engine.grid import OccupancyGrid
from explorekit.nn.saliency import SaliencyMap


class NoSaliency:
    """S = 0 everywhere; the base strategies NF, IG and IG* of the paper."""

    name: ClassVar[str] = "none"

    @dataclass
    class Config:
        pass

    def __init__(self, config: NoSaliency.Config, *, seed: int = 0) -> None:
        self.config = config

    def compute(self, known: OccupancyGrid) -> SaliencyMap | None:
        return None
