"""The embedded 2-D simulator plugin."""

from __future__ import annotations

from explorekit.hookspecs import hookimpl
from explorekit_grid2d.simulator import Grid2DSimulator


@hookimpl
def explorekit_register_simulators() -> list[type]:
    return [Grid2DSimulator]
