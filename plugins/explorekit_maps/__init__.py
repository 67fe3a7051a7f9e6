"""Map sources: the bundled KTH floor plans, any ROS map_server folder and procedural floor plans."""

from __future__ import annotations

from explorekit.hookspecs import hookimpl
from explorekit_maps.procedural import ProceduralMap
from explorekit_maps.sources import BundledMap, MapServerFolder


@hookimpl
def explorekit_register_map_sources() -> list[type]:
    return [BundledMap, MapServerFolder, ProceduralMap]
