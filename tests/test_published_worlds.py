"""Published worlds: the free space of the published maps' train environments, walled in, as simulator buildings."""

from __future__ import annotations

import csv
from collections import Counter
from pathlib import Path

import cv2
import numpy as np
import pytest

from explorekit.engine.grid import CellState
from explorekit.engine.maps import default_start, reachable_area
from training.buildings import SplitError, buildings_of
from training.conf_io import load_config
from training.generate import generate, plan_episodes
from training.published import write_dataset
from training.published_worlds import PublishedWorldError, last_maps, load_world, main, world_of, world_sources

SOURCE = Path(__file__).resolve().parents[2] / "shared" / "maps" / "published_kth_mit"
pytestmark = pytest.mark.skipif(not (SOURCE / "manifest.csv").is_file(), reason=f"the published collection is not at {SOURCE}")


@pytest.fixture(scope="module")
def manifest(tmp_path_factory) -> tuple[Path, list[dict[str, str]]]:
    out = tmp_path_factory.mktemp("published")
    rows = write_dataset(SOURCE, out)
    return out / "manifest.csv", rows


def test_worlds_come_from_train_environments_only_with_a_seeded_size(manifest) -> None:
    path, rows = manifest
    split = {row["building"]: row["split"] for row in rows}
    train = sorted(e for e, s in split.items() if s == "train")
    sources = world_sources(path, len(train), (40.0, 100.0))
    assert [s.environment for s in sources] == train
    assert all(40.0 <= s.longer_side_m <= 100.0 for s in sources)
    assert len({s.longer_side_m for s in sources}) > len(sources) // 2
    assert world_sources(path, 5, (40.0, 100.0)) == sources[:5]
    time_of = {path.parent / row["path"]: (row["building"], row["run"], float(row["time_s"])) for row in rows}
    for source in sources:
        environment, run, time_s = time_of[source.image]
        own = [r for r in rows if r["building"] == environment]
        assert environment == source.environment and run == min(r["run"] for r in own)
        assert time_s == max(float(r["time_s"]) for r in own if r["run"] == run)
    with pytest.raises(PublishedWorldError, match=f"{len(train) + 1} published worlds asked for"):
        world_sources(path, len(train) + 1, (40.0, 100.0))
    with pytest.raises(PublishedWorldError, match="longer_side_m"):
        world_sources(path, 1, (100.0, 40.0))
    with pytest.raises(PublishedWorldError, match="does not exist; write it with `python -m training.published`"):
        world_sources(path.parent / "absent.csv", 1, (40.0, 100.0))


def test_a_world_is_one_closed_free_region_of_its_drawn_length(manifest) -> None:
    path, _ = manifest
    for source in world_sources(path, 6, (40.0, 100.0)):
        gt = load_world(source, 0.1, f"published_{source.environment}")
        data = gt.grid.data
        assert (data[[0, -1], :] == CellState.OCCUPIED).all() and (data[:, [0, -1]] == CellState.OCCUPIED).all()
        free = (data == CellState.FREE).astype(np.uint8)
        assert cv2.connectedComponents(free, connectivity=4)[0] == 2  # background and one free region
        rows, cols = np.nonzero(free)
        longer = max(rows.max() - rows.min() + 1, cols.max() - cols.min() + 1) * 0.1
        assert abs(longer - source.longer_side_m) <= 0.2
        assert set(np.unique(data)) == {CellState.FREE, CellState.OCCUPIED}
        reachable = reachable_area(gt, default_start(gt, 0.2), 0.2)
        assert reachable.any() and not (reachable & (data != CellState.FREE)).any()


def test_each_world_is_the_last_snapshot_of_its_first_run(manifest) -> None:
    path, rows = manifest
    train = [row for row in rows if row["split"] == "train"]
    runs: dict[str, dict[str, list[dict[str, str]]]] = {}
    for row in train:
        runs.setdefault(row["building"], {}).setdefault(row["run"], []).append(row)
    assert any(len(by_run) > 1 for by_run in runs.values())  # the choice of run is exercised
    expected = {building: path.parent / max(by_run[min(by_run)], key=lambda row: float(row["time_s"]))["path"]
                for building, by_run in runs.items()}
    assert last_maps(path) == expected


def test_rays_and_stray_free_pixels_are_not_rooms() -> None:
    grey = np.full((200, 200), 205, np.uint8)
    grey[50:90, 50:90] = 254           # the room
    grey[69, 90:180] = 254             # a one-pixel ray out of it into the unknown
    grey[69:71, 10:50] = 254           # a two-pixel one
    grey[150:160, 150:160] = 254       # a free blob apart from the room
    gt = world_of(grey, 4.0, 0.1, "room")
    free = gt.grid.data == CellState.FREE
    assert free.sum() == 40 * 40 and gt.grid.data.shape == (44, 44)
    with pytest.raises(PublishedWorldError, match="no free region"):
        world_of(np.full((50, 50), 205, np.uint8), 4.0, 0.1, "empty")


def test_only_the_train_split_runs_published_worlds(manifest) -> None:
    path, _ = manifest
    section = {"published_worlds": {"manifest": str(path), "count": 2, "longer_side_m": [40.0, 100.0]}}
    assert [b.kind for b in buildings_of("train", section, 0, 0.5)] == ["published", "published"]
    with pytest.raises(SplitError, match="only the train split runs published worlds"):
        buildings_of("val", section, 1_000_000, 0.5)


def test_the_simpub_configs_plan_one_noisy_and_one_clean_run_per_train_environment(manifest) -> None:
    path, rows = manifest
    cfg = load_config("generate_simpub", [f"splits.train.published_worlds.manifest={path}"])
    plan = plan_episodes(cfg)
    train = {row["building"] for row in rows if row["split"] == "train"}
    assert Counter((e.building.split, e.building.kind) for e in plan) == {("train", "published"): len(train)}
    assert {e.building.building_id for e in plan} == {f"published_{e}" for e in train}
    assert all(e.lidar and e.slam for e in plan)
    clean = plan_episodes(load_config("generate_simpubclean", [f"splits.train.published_worlds.manifest={path}"]))
    assert {e.building for e in clean} == {e.building for e in plan} and not any(e.lidar or e.slam for e in clean)


def test_episodes_on_two_worlds_are_labelled_and_drawn_beside_their_maps(manifest, tmp_path) -> None:
    path, _ = manifest
    dataset = tmp_path / "simpub"
    cfg = load_config("generate_simpub", [f"splits.train.published_worlds.manifest={path}", "splits.train.published_worlds.count=2",
                                          f"dataset_dir={dataset}", "max_time_s=300", "min_final_coverage=0.0", "progress=false"])
    with generate(cfg).open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    sources = world_sources(path, 2, (40.0, 100.0))
    assert {row["building"] for row in rows} == {f"published_{s.environment}" for s in sources}
    assert {row["label"] for row in rows} == {"explored", "not-explored"} and all((dataset / row["path"]).is_file() for row in rows)
    assert main([str(dataset), str(tmp_path / "worlds.png"), "--count", "2"]) == 0
    figure = cv2.imread(str(tmp_path / "worlds.png"), cv2.IMREAD_UNCHANGED)
    assert figure is not None and figure.shape == (3 * 216, 2 * 216)  # grey; two worlds, three panels each
    with pytest.raises(PublishedWorldError, match="names no splits.train.published_worlds"):
        main([str(tmp_path), str(tmp_path / "none.png")])
