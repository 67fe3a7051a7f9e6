"""Map sources: the bundled KTH floor plans and any ROS map_server folder."""

from __future__ import annotations

from explorekit.hookspecs import hookimpl
from explorekit_maps.sources import BundledMap, MapServerFolder


@hookimpl
def explorekit_register_map_sources() -> list[type]:
    return [BundledMap, MapServerFolder]
