"""``bundled`` serves the maps shipped in ``data/`` by id (``kth_<id>``); ``map_server`` reads any folder."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from explorekit.engine.maps import GroundTruthMap, load_map_server
from explorekit.validation import ConfigError

DATA = Path(__file__).parent / "data"


def bundled_maps() -> dict[str, Path]:
    """Every bundled map id and its YAML file: ``kth_50052750`` → data/kth/50052750.yaml."""
    folders = [folder for folder in sorted(DATA.iterdir()) if folder.is_dir()]
    return {f"{folder.name}_{yaml.stem}": yaml for folder in folders for yaml in sorted(folder.glob("*.yaml"))}


class BundledMap:
    """A floor plan shipped with explorekit, selected by id."""

    name: ClassVar[str] = "bundled"

    @dataclass
    class Config:
        id: str = "kth_50052750"

        def __post_init__(self) -> None:
            known = bundled_maps()
            if self.id not in known:
                raise ConfigError(f"map.id={self.id!r} is not a bundled map; bundled maps: {', '.join(sorted(known))}")

    def __init__(self, config: BundledMap.Config) -> None:
        self.config = config

    def load(self) -> GroundTruthMap:
        return load_map_server(bundled_maps()[self.config.id], map_id=self.config.id)


class MapServerFolder:
    """Any ROS map_server map: a YAML file next to its PNG/PGM image.

    A real SLAM map keeps its unknown cells (unexplored edges, ray fans, specks): they are outside the
    world, never entered, seen through or counted as reachable (``explorekit.engine.maps``).
    """

    name: ClassVar[str] = "map_server"

    @dataclass
    class Config:
        path: str = ""
        id: str | None = None

        def __post_init__(self) -> None:
            if not self.path:
                raise ConfigError("map.path is required for map source 'map_server': give the map's YAML file")

    def __init__(self, config: MapServerFolder.Config) -> None:
        self.config = config

    def load(self) -> GroundTruthMap:
        path = Path(self.config.path).expanduser()
        return load_map_server(path, map_id=self.config.id or path.stem)
