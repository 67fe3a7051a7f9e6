"""Simulation worlds drawn from the published gmapping maps: the free space of a run's last map, walled in.

The simulated train split holds four KTH plans (and tiles of them) beside procedural buildings, while
the published data set holds the gmapping maps of 182 train-split KTH and MIT environments. The last map
of each such run shows the whole floor its robot reached. Its free pixels, walled in on every side, make
a closed building of that layout for the simulator. Exploring it with our robot gives snapshots of real
floor plans, labelled by the rule against our own final map, with no building of the held-out set or
of the published val split among them.

The map is read at the published image's resolution (the whole map resized into 500 px). Free pixels
that no 3 × 3 block of free pixels covers are dropped: rays and slivers, not rooms. So is every free
region but the largest (4-connected). The rest is walls and furniture: the unknown pockets inside the
free space become obstacles. The image's scale is not published, so each world draws the length of its
longer side from ``longer_side_m`` (seeded by its id), and the free mask is resized to cells of
``resolution_m``.

``python -m training.published_worlds DATASET OUT.png [--count N]``: the figure of the model card, from a
data set that ``training.generate`` made on the worlds. Per world: the published map it is made of, the
world, and the last snapshot of its first episode.
"""

from __future__ import annotations

import argparse
import csv
import zlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from explorekit.engine.grid import CellState, OccupancyGrid
from explorekit.engine.maps import GroundTruthMap
from explorekit.nn.render import EXTERNAL_FREE_MIN
from training.data import generation_config, read_manifest

WALL_CELLS = 2  # the frame of wall cells left around the free space
WORLD_RESOLUTION_M = 0.1  # the cells of a world, as the bundled KTH plans'
TRAIN = "train"  # the only split whose environments become worlds
FIGURE_DPI = 90


class PublishedWorldError(ValueError):
    """A published map that gives no world, or a manifest that names no such map."""


@dataclass(frozen=True)
class WorldSource:
    """The map a world is made of: its environment, the image of the run's last snapshot, and its longer side in metres."""

    environment: str
    image: Path
    longer_side_m: float


def last_maps(manifest: Path) -> dict[str, Path]:
    """Per train environment of a ``training.published`` manifest: the image of the latest snapshot of its first run."""
    if not manifest.is_file():
        raise PublishedWorldError(f"published manifest {manifest} does not exist; write it with `python -m training.published`")
    with manifest.open(newline="") as handle:
        rows = [row for row in csv.DictReader(handle) if row["split"] == TRAIN]
    if not rows:
        raise PublishedWorldError(f"{manifest} has no {TRAIN!r} rows")
    return {environment: manifest.parent / row["path"] for environment, row in sorted(latest_of_first_runs(rows).items())}


def latest_of_first_runs(rows: Iterable[Mapping[str, str]]) -> dict[str, Mapping[str, str]]:
    """Per building of manifest rows: the row of the latest snapshot of its first run (runs ordered by name)."""
    first: dict[str, Mapping[str, str]] = {}
    for row in rows:
        current = first.get(row["building"])
        if current is None or (row["run"], -float(row["time_s"])) < (current["run"], -float(current["time_s"])):
            first[row["building"]] = row
    return first


def world_sources(manifest: Path, count: int, longer_side_m: tuple[float, float]) -> list[WorldSource]:
    """The first ``count`` train environments by name, each with its seeded longer side in ``longer_side_m``."""
    low, high = (float(v) for v in longer_side_m)
    if not 0 < low <= high:
        raise PublishedWorldError(f"longer_side_m {list(longer_side_m)} must be two lengths 0 < low <= high")
    maps = list(last_maps(manifest).items())
    if count > len(maps):
        raise PublishedWorldError(f"{count} published worlds asked for, but {manifest} has {len(maps)} {TRAIN!r} environments")
    out = []
    for environment, image in maps[:count]:
        rng = np.random.default_rng([zlib.crc32(environment.encode()), 11])
        out.append(WorldSource(environment, image, round(float(rng.uniform(low, high)), 2)))
    return out


def world_of(grey: np.ndarray, longer_side_m: float, resolution_m: float, map_id: str) -> GroundTruthMap:
    """The closed building of one published map image: its kept free pixels free, every other cell a wall."""
    free = (np.asarray(grey) >= EXTERNAL_FREE_MIN).astype(np.uint8)
    free = cv2.morphologyEx(free, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    count, labels, stats, _ = cv2.connectedComponentsWithStats(free, connectivity=4)
    if count < 2:
        raise PublishedWorldError(f"{map_id}: the map has no free region wider than two pixels")
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    x, y, w, h = (int(v) for v in stats[largest, :4])
    region = (labels[y : y + h, x : x + w] == largest).astype(np.uint8)
    scale = longer_side_m / max(w, h) / resolution_m
    cells = cv2.resize(region, (max(1, round(w * scale)), max(1, round(h * scale))), interpolation=cv2.INTER_NEAREST)
    data = np.full((cells.shape[0] + 2 * WALL_CELLS, cells.shape[1] + 2 * WALL_CELLS), CellState.OCCUPIED, dtype=np.int8)
    data[WALL_CELLS:-WALL_CELLS, WALL_CELLS:-WALL_CELLS][cells > 0] = CellState.FREE
    return GroundTruthMap(map_id, OccupancyGrid(data, resolution_m), None, "published_kth_mit")


def load_world(source: WorldSource, resolution_m: float, map_id: str) -> GroundTruthMap:
    """``world_of`` the image of ``source``; raises ``PublishedWorldError`` naming a file that cannot be read."""
    grey = cv2.imread(str(source.image), cv2.IMREAD_GRAYSCALE)
    if grey is None:
        raise PublishedWorldError(f"{source.image}: cannot be read as a grey image (world {map_id})")
    return world_of(grey, source.longer_side_m, resolution_m, map_id)


def worlds_figure(dataset: Path, out: Path, count: int) -> Path:
    """Write the figure of the first ``count`` worlds of a data set generated on them (module docstring) to ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    worlds = generation_config(dataset).get("splits", {}).get(TRAIN, {}).get("published_worlds")
    if not worlds:
        raise PublishedWorldError(f"{dataset} is no data set of training.generate on published worlds "
                                  "(its generate_config.json names no splits.train.published_worlds)")
    sources = world_sources(Path(worlds["manifest"]), min(count, int(worlds["count"])), tuple(worlds["longer_side_m"]))
    last = {building: row["path"] for building, row in latest_of_first_runs(read_manifest(dataset)).items()}
    fig, axes = plt.subplots(3, len(sources), figsize=(2.4 * len(sources), 7.2), squeeze=False)
    for k, source in enumerate(sources):
        world = load_world(source, WORLD_RESOLUTION_M, source.environment)
        snapshot = last.get(f"published_{source.environment}")
        panels = [(cv2.imread(str(source.image), cv2.IMREAD_GRAYSCALE), source.environment),
                  (np.where(world.grid.data == CellState.FREE, 254, 0).astype(np.uint8), f"world, {source.longer_side_m:.0f} m"),
                  (cv2.imread(str(dataset / snapshot), cv2.IMREAD_GRAYSCALE) if snapshot else np.full((8, 8), 205, np.uint8),
                   "last snapshot" if snapshot else "no episode kept")]
        for row, (panel, title) in enumerate(panels):
            axes[row, k].imshow(panel, cmap="gray", vmin=0, vmax=255)
            axes[row, k].set_title(title, fontsize=7)
            axes[row, k].axis("off")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=FIGURE_DPI)
    plt.close(fig)
    cv2.imwrite(str(out), cv2.imread(str(out), cv2.IMREAD_GRAYSCALE), [cv2.IMWRITE_PNG_COMPRESSION, 9])  # all grey
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="training.published_worlds", description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path, help="a data set generated on the worlds (generate_simpub)")
    parser.add_argument("out", type=Path)
    parser.add_argument("--count", type=int, default=6)
    args = parser.parse_args(argv)
    print(worlds_figure(args.dataset, args.out, args.count))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
