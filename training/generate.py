"""Dataset generation: exploration episodes on the training buildings → labelled map snapshots.

``python -m training.generate [overrides]`` (config ``training/conf/generate.yaml``). Each episode runs
one strategy from one random start on one building with randomised LiDAR noise and SLAM registration
error (or, in a section's ``<kind>_clean_runs``, the simulator's own LiDAR and a perfect map), renders
the known map every ``interval_s`` of simulated time (``image_format``: our ``render`` framing or the
``published`` format of the public data sets), and labels every snapshot against the episode's final map
(``training.labels``). Procedural buildings are furnished with clutter drawn per building. Images go to
``<dataset>/<split>/<EXPLORED|NOT_EXPLORED>/`` and one row per image to ``<dataset>/manifest.csv``. With
``missing_maps`` each not-explored snapshot also gets what it misses against the final map, drawn in its
image's frame (``training.missing_maps``), under ``<dataset>/missing/`` (the manifest's ``missing`` column).
Episodes run in parallel (joblib, ``n_jobs``) behind a tqdm bar; each finished episode leaves
``<dataset>/episodes/<id>.json``, so a rerun skips it and an interrupted generation resumes.
"""

from __future__ import annotations

import csv
import json
import sys
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from joblib import Parallel, delayed
from tqdm import tqdm

from explorekit.engine.grid import CellState
from explorekit.engine.maps import load_map_server, reachable_area
from explorekit.engine.transform import ImageTransform
from explorekit.hookspecs import hookimpl
from explorekit.nn.model import CLASS_NAMES, NOT_EXPLORED
from explorekit.nn.render import published_format, published_frame, render_grid
from explorekit.validation import ConfigError, check_choice, check_range
from training.buildings import SPLITS, Building, buildings_of, check_splits, outside_fraction, random_start
from training.conf_io import load_config, parse_args
from training.labels import LabelRule, label_snapshot, rule_from_mapping
from training.missing_maps import MISSING_FOLDER, draw_missing

FOLDERS = {CLASS_NAMES[0]: "NOT_EXPLORED", CLASS_NAMES[1]: "EXPLORED"}
MANIFEST_FIELDS = ("building", "run", "split", "strategy", "seed", "time_s", "coverage", "label",
                   "missing_fraction", "largest_cluster", "branch", "path")
STRATEGIES = ("nf", "ig", "ig_star")
IMAGE_FORMATS = ("render", "published")
# realism keys drawn per episode for the simulator's SLAM error (simulator.slam.<key>), and per building for clutter.
SLAM_KEYS = {"slam_sigma_xy_m": "sigma_xy_m", "slam_sigma_theta_deg": "sigma_theta_deg"}
CLUTTER_KEY = "clutter_per_100m2"


@dataclass(frozen=True)
class Episode:
    """One episode to run: building, run index, strategy, seed, and the sensor noise and SLAM error drawn for it."""

    building: Building
    run: int
    strategy: str
    seed: int
    lidar: dict[str, float]
    slam: dict[str, float]

    @property
    def episode_id(self) -> str:
        return f"{self.building.building_id}__r{self.run}_{self.strategy}"


class SnapshotRecorder:
    """Observer that renders the known map every ``interval_s`` simulated seconds and keeps its free mask.

    ``image_format`` ``render`` frames the known cells (``render_grid`` with ``margin_m`` and
    ``interpolation``); ``published`` writes the whole grid in the published format (``published_format``).
    """

    def __init__(self, interval_s: float, size: int, margin_m: float, interpolation: str, reachable: np.ndarray,
                 image_format: str = "render") -> None:
        self.interval_s = interval_s
        self.size, self.margin_m, self.interpolation = size, margin_m, interpolation
        self.image_format = image_format
        self.reachable = reachable
        self.total = max(1, int(reachable.sum()))
        self.next_time = 0.0
        self.snapshots: list[tuple[float, float, np.ndarray, bytes, ImageTransform]] = []
        self.last: Any = None

    def take(self, time_s: float, known: Any) -> None:
        """Render ``known`` now and keep its free mask (packed) with the time, the coverage and the image's frame."""
        free = known.data == CellState.FREE
        coverage = float(np.count_nonzero(free & self.reachable)) / self.total
        if self.image_format == "published":
            image, transform = published_format(known, self.size), published_frame(known.shape, self.size)
        else:
            image, transform = render_grid(known, self.size, self.margin_m, self.interpolation)  # type: ignore[arg-type]
        packed = zlib.compress(np.packbits(free).tobytes(), 1)
        self.snapshots.append((time_s, coverage, image, packed, transform))

    @hookimpl
    def explorekit_scan(self, event: Any) -> None:
        self.last = event
        if event.time_s >= self.next_time:
            self.take(event.time_s, event.known)
            self.next_time = event.time_s + self.interval_s


def _run_count(section: dict[str, Any], split: str, key: str, required: bool) -> int:
    """A section's episode count per building: a non-negative integer (absent and optional → 0)."""
    value = section[key] if required else section.get(key, 0)
    check_range(f"splits.{split}.{key}", value, low=0, integer=True)
    return int(value)


def plan_episodes(cfg: dict[str, Any]) -> list[Episode]:
    """Every episode of the configured data set, in a fixed order (strategy, seed and noise from the run index).

    A section's ``<kind>_runs`` episodes per building draw their LiDAR noise and then their SLAM error
    from ``realism``; its ``<kind>_clean_runs`` further episodes run the simulator's own LiDAR and map
    (``conf/simulator``), the sensor of ``explorekit run``, whose cleaner maps the classifier has to judge
    in experiments. Clean runs come after the noisy ones, so adding them leaves every existing episode as
    it was; the SLAM error is drawn after the seed, so it leaves every episode's noise and seed as they were.
    """
    splits = cfg["splits"]
    check_splits({name: list(section.get("kth", [])) for name, section in splits.items()})
    realism = cfg["realism"]
    strategies = list(cfg["strategies"])
    for name in strategies:
        check_choice("strategies", name, STRATEGIES)
    episodes = []
    for offset, split in enumerate(SPLITS):
        if split not in splits:
            continue
        section = splits[split]
        for building in buildings_of(split, section, offset * 1_000_000, float(cfg["rotated_fraction"]), cfg.get("kth_tiles")):
            runs = _run_count(section, split, f"{building.kind}_runs", required=True)
            clean = _run_count(section, split, f"{building.kind}_clean_runs", required=False)
            for run in range(runs + clean):
                rng = np.random.default_rng([zlib.crc32(building.building_id.encode()), run])
                lidar = {} if run >= runs else {
                    "noise_sigma_m": round(float(rng.uniform(*realism["noise_sigma_m"])), 4),
                    "dropout": round(float(rng.uniform(*realism["dropout"])), 3),
                    "beams": int(rng.choice(realism["beams"])),
                    "range_m": round(float(rng.uniform(*realism["range_m"])), 2),
                }
                strategy = strategies[(run + zlib.crc32(building.building_id.encode())) % len(strategies)]
                seed = int(rng.integers(0, 2**31 - 1))
                slam = {} if run >= runs else _draw_slam(realism, rng)
                episodes.append(Episode(building, run, strategy, seed, lidar, slam))
    return episodes


def _draw_slam(realism: dict[str, Any], rng: np.random.Generator) -> dict[str, float]:
    """An episode's SLAM error (``simulator.slam`` keys), uniform in the ``realism`` ranges; {} when they are all [0, 0]."""
    if all(float(realism[key][1]) == 0.0 for key in SLAM_KEYS):
        return {}
    return {name: round(float(rng.uniform(*realism[key])), 4) for key, name in SLAM_KEYS.items()}


def procedural_options(cfg: dict[str, Any], building: Building) -> dict[str, Any]:
    """The options a building is generated with: the config's ``procedural`` section plus, for a procedural
    building, its clutter, drawn uniformly in ``realism.clutter_per_100m2`` from the building's id (so every
    run of a building meets the same furniture)."""
    options = dict(cfg["procedural"])
    low, high = (float(v) for v in cfg["realism"][CLUTTER_KEY])
    if building.kind == "procedural" and high > 0:
        rng = np.random.default_rng([zlib.crc32(building.building_id.encode()), 2])
        options[CLUTTER_KEY] = round(float(rng.uniform(low, high)), 2)
    return options


def run_one(episode: Episode, cfg: dict[str, Any], dataset: Path) -> list[dict[str, Any]]:
    """Run one episode, write its labelled snapshots and its done marker; return its manifest rows."""
    from explorekit.config import compose
    from explorekit.runner import run_episode

    marker = dataset / "episodes" / f"{episode.episode_id}.json"
    if marker.exists():
        return json.loads(marker.read_text())["rows"]
    building = episode.building
    options = procedural_options(cfg, building)
    yaml_path = building.materialise(dataset / "maps", options)
    gt = load_map_server(yaml_path, building.building_id)
    radius = float(cfg["robot_radius_m"])
    start = random_start(gt, radius, np.random.default_rng(episode.seed))
    overrides = [
        "map=map_server", f"map.path={yaml_path}", f"map.id={building.building_id}",
        f"map.start=[{start.x},{start.y},{start.theta}]", "tracking=none", f"strategy={episode.strategy}",
        f"seed={episode.seed}", "runner.progress=false", f"simulator.robot_radius_m={radius}",
        f"simulator.max_time_s={cfg['max_time_s']}",
        *[f"simulator.lidar.{key}={value}" for key, value in episode.lidar.items()],
        *[f"simulator.slam.{key}={value}" for key, value in episode.slam.items()],
    ]
    recorder = SnapshotRecorder(float(cfg["interval_s"]), int(cfg["image_size"]), float(cfg["margin_m"]),
                                str(cfg["interpolation"]), reachable_area(gt, start, radius), str(cfg["image_format"]))
    work = dataset / "episodes" / episode.episode_id
    result = run_episode(compose(overrides), work, observers=(recorder,))
    if result.status == "failed":
        raise RuntimeError(f"episode {episode.episode_id} failed: {result.reason}")
    if recorder.last is not None and recorder.snapshots[-1][0] < recorder.last.time_s:
        recorder.take(recorder.last.time_s, recorder.last.known)
    final = recorder.last.known.data
    rule = rule_from_mapping(dict(cfg["labels"]))
    rows = _write_snapshots(episode, recorder, final, rule, dataset, bool(cfg["missing_maps"]))
    marker.write_text(json.dumps({"episode": asdict(episode), "status": result.status, "sim_time_s": result.sim_time_s,
                                  "clutter_per_100m2": options.get(CLUTTER_KEY, 0.0), "label_rule": rule.version,
                                  "rows": rows}))
    return rows


def _write_snapshots(episode: Episode, recorder: SnapshotRecorder, final: np.ndarray, rule: LabelRule,
                     dataset: Path, missing_maps: bool) -> list[dict[str, Any]]:
    rows = []
    shape = final.shape
    final_free = (final == CellState.FREE) & recorder.reachable
    for time_s, coverage, image, packed, transform in recorder.snapshots:
        free = np.unpackbits(np.frombuffer(zlib.decompress(packed), np.uint8), count=final.size).reshape(shape).astype(bool)
        snapshot = np.where(free, CellState.FREE, CellState.UNKNOWN).astype(np.int8)
        decision = label_snapshot(snapshot, final, rule, recorder.reachable)
        relative = Path(episode.building.split) / FOLDERS[decision.name] / f"{episode.episode_id}_t{int(round(time_s)):06d}.png"
        (dataset / relative).parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(dataset / relative), image)
        rows.append({
            "building": episode.building.building_id, "run": episode.run, "split": episode.building.split,
            "strategy": episode.strategy, "seed": episode.seed, "time_s": round(time_s, 2), "coverage": round(coverage, 4),
            "label": decision.name, "missing_fraction": round(decision.missing_fraction, 5),
            "largest_cluster": decision.largest_cluster, "branch": decision.branch, "path": relative.as_posix(),
        })
        if missing_maps and decision.name == CLASS_NAMES[NOT_EXPLORED]:
            missing = Path(MISSING_FOLDER) / relative
            (dataset / missing).parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(dataset / missing), draw_missing(final_free & ~free, transform))
            rows[-1]["missing"] = missing.as_posix()
    return rows


def _leaking(episodes: list[Episode], cfg: dict[str, Any], dataset: Path) -> set[str]:
    """Buildings whose robot can leave the building (more than ``max_outside_fraction`` of the reachable area outside)."""
    buildings = {e.building.building_id: e.building for e in episodes}
    leaking = set()
    for building_id, building in buildings.items():
        yaml_path = dataset / "maps" / building_id / f"{building_id}.yaml"
        if building.kind == "procedural" and yaml_path.exists():
            gt = load_map_server(yaml_path, building_id)
            if outside_fraction(gt, float(cfg["robot_radius_m"])) > float(cfg["max_outside_fraction"]):
                leaking.add(building_id)
    return leaking


def keep_complete(rows: list[dict[str, Any]], min_final_coverage: float, leaking: set[str], dataset: Path) -> list[dict[str, Any]]:
    """The rows of the episodes that ended with at least ``min_final_coverage`` of their reachable area known, on closed buildings.

    A run that stopped early (start boxed in by noise, or the time limit on a huge plan) has a final
    map that misses whole wings, so its late snapshots would be labelled ``explored`` wrongly; a run
    on a ``leaking`` building explores the space around it. Their images move to
    ``<dataset>/excluded/`` and they leave the manifest.
    """
    final: dict[tuple[str, int, str], float] = {}
    for row in rows:
        final[(row["building"], row["run"], row["strategy"])] = row["coverage"]
    kept = []
    for row in rows:
        if final[(row["building"], row["run"], row["strategy"])] >= min_final_coverage and row["building"] not in leaking:
            kept.append(row)
            continue
        for image in filter(None, (row["path"], row.get("missing"))):
            source, target = dataset / image, dataset / "excluded" / image
            if source.exists():
                target.parent.mkdir(parents=True, exist_ok=True)
                source.replace(target)
    return kept


def write_manifest(rows: list[dict[str, Any]], path: Path) -> Path:
    """Write the manifest CSV (one row per snapshot, ``MANIFEST_FIELDS``, and ``missing`` when a row has one) atomically."""
    tmp = path.with_name(path.name + ".tmp")
    fields = (*MANIFEST_FIELDS, "missing") if any("missing" in row for row in rows) else MANIFEST_FIELDS
    with tmp.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields, restval="")
        writer.writeheader()
        writer.writerows(rows)
    tmp.replace(path)
    return path


def validate(cfg: dict[str, Any]) -> None:
    """Range checks of the generation options, before any episode starts."""
    check_range("interval_s", cfg["interval_s"], low=0.0, low_open=True)
    check_range("image_size", cfg["image_size"], low=32, high=1024, integer=True)
    check_range("margin_m", cfg["margin_m"], low=0.0)
    check_range("n_jobs", cfg["n_jobs"], low=1, high=64, integer=True)
    check_range("rotated_fraction", cfg["rotated_fraction"], low=0.0, high=1.0)
    check_range("max_time_s", cfg["max_time_s"], low=0.0, low_open=True)
    check_range("min_final_coverage", cfg["min_final_coverage"], low=0.0, high=1.0)
    check_range("max_outside_fraction", cfg["max_outside_fraction"], low=0.0, high=1.0)
    check_choice("interpolation", cfg["interpolation"], ("nearest", "area"))
    check_choice("image_format", cfg["image_format"], IMAGE_FORMATS)
    for key, high in (("slam_sigma_xy_m", 1.0), ("slam_sigma_theta_deg", 10.0), (CLUTTER_KEY, 20.0)):
        if key not in cfg["realism"]:
            raise ConfigError(f"realism.{key} is missing: give a [low, high] range ([0.0, 0.0] for none)")
        for end in cfg["realism"][key]:
            check_range(f"realism.{key}", end, low=0.0, high=high)
    for key, pair in cfg["realism"].items():
        if key != "beams" and (len(pair) != 2 or pair[0] > pair[1]):
            raise ConfigError(f"realism.{key}={pair!r} must be a [low, high] pair with low ≤ high")
    rule_from_mapping(dict(cfg["labels"]))


def generate(cfg: dict[str, Any]) -> Path:
    """Run (or resume) every planned episode and write the manifest; returns the manifest's path."""
    validate(cfg)
    dataset = Path(cfg["dataset_dir"]).expanduser().resolve()
    (dataset / "episodes").mkdir(parents=True, exist_ok=True)
    episodes = plan_episodes(cfg)
    (dataset / "generate_config.json").write_text(json.dumps(cfg, indent=2))
    jobs = Parallel(n_jobs=int(cfg["n_jobs"]), return_as="generator_unordered")(
        delayed(run_one)(episode, cfg, dataset) for episode in episodes
    )
    rows: list[dict[str, Any]] = []
    for episode_rows in tqdm(jobs, total=len(episodes), desc="episodes", unit="ep", disable=not cfg.get("progress", True)):
        rows.extend(episode_rows)
    rows = keep_complete(rows, float(cfg["min_final_coverage"]), _leaking(episodes, cfg, dataset), dataset)
    rows.sort(key=lambda r: (SPLITS.index(r["split"]), r["building"], r["run"], r["time_s"]))
    return write_manifest(rows, dataset / "manifest.csv")


def main(argv: list[str] | None = None) -> int:
    """``python -m training.generate [key=value ...]``: Hydra overrides of ``training/conf/generate.yaml``."""
    parsed = parse_args("training.generate", "generate", sys.argv[1:] if argv is None else argv)
    if parsed is None:
        return 0
    manifest = generate(load_config(*parsed))
    counts: dict[tuple[str, str], int] = {}
    with manifest.open() as handle:
        for row in csv.DictReader(handle):
            counts[(row["split"], row["label"])] = counts.get((row["split"], row["label"]), 0) + 1
    print(f"manifest: {manifest}")
    for (split, label), count in sorted(counts.items()):
        print(f"  {split:5s} {label:12s} {count}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
