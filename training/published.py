"""The published KTH + MIT labelled maps as a training data set, split by environment.

``python -m training.published SOURCE OUT [--val-fraction F] [--min-change F]`` reads the published
collection's ``manifest.csv`` (``file, environment, run, time, label, …``; 500 × 500 gmapping maps of
KTH and MIT buildings) and writes ``OUT/manifest.csv`` in the layout ``training.train`` reads
(``path, split, label, building, run, coverage, …``), with ``OUT/images`` a link to ``SOURCE``, so no
image is copied.

- Split by environment: every snapshot of one environment lands in one split, chosen by a hash of its
  name (``val`` for about ``val_fraction`` of the environments), so validation never sees a building
  that training saw and the split does not depend on the order of the manifest.
- Near-duplicate training snapshots are dropped: within a run (in time order) a snapshot whose
  three-level map differs from the last kept one of the same label in fewer than ``min_change`` of
  its pixels adds no information, only weight. Validation keeps every snapshot, so its figures are
  comparable with the published classifier's on the same images.
- ``coverage`` is the snapshot's time over its run's last time, the order ``late_weight`` needs; the
  collection records no true coverage.
- ``saliency`` is the published classifier's Grad-CAM heat of the map (``saliency/<name>``), which
  ``training.train saliency_weight`` can distil into our CAM.
"""

from __future__ import annotations

import argparse
import csv
import sys
import zlib
from collections import defaultdict
from pathlib import Path

import numpy as np

from explorekit.nn.render import read_map_image, snap_levels
from training.data import DatasetError

FIELDS = ("path", "split", "label", "building", "run", "time_s", "coverage", "published_prediction", "saliency", "source")
REQUIRED = ("file", "environment", "run", "time", "label")


def environment_split(environment: str, val_fraction: float) -> str:
    """``val`` or ``train`` for an environment, by a stable hash of its name."""
    return "val" if zlib.crc32(environment.encode()) % 1000 < round(1000 * val_fraction) else "train"


def read_source(source: Path) -> list[dict[str, str]]:
    """The published manifest's rows; a ``DatasetError`` naming what is missing."""
    manifest = source / "manifest.csv"
    if not manifest.is_file():
        raise DatasetError(f"{source} has no manifest.csv; expected the published KTH + MIT collection")
    with manifest.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        raise DatasetError(f"{manifest} lists no image")
    missing = [key for key in REQUIRED if key not in rows[0]]
    if missing:
        raise DatasetError(f"{manifest} lacks the columns {missing}")
    return rows


def build_rows(source: Path, rows: list[dict[str, str]], val_fraction: float, min_change: float) -> list[dict[str, str]]:
    """The training manifest rows: split by environment, near-duplicates dropped, time-ordered within each run."""
    runs: dict[tuple[str, str], list[dict[str, str]]] = defaultdict(list)
    for row in rows:
        runs[(row["environment"], row["run"])].append(row)
    out = []
    for (environment, run), members in sorted(runs.items()):
        split = environment_split(environment, val_fraction)
        members.sort(key=lambda r: float(r["time"]))
        last_time = max(float(members[-1]["time"]), 1e-9)
        kept: dict[str, np.ndarray] = {}
        for row in members:
            if split == "train" and _repeats(kept, row["label"], snap_levels(read_map_image(source / row["file"])), min_change):
                continue
            out.append({"path": f"images/{row['file']}", "split": split,
                        "label": row["label"], "building": environment, "run": run, "time_s": row["time"],
                        "coverage": f"{float(row['time']) / last_time:.4f}",
                        "published_prediction": row.get("published_prediction", ""),
                        "saliency": _saliency_path(source, row["file"]), "source": "published_kth_mit"})
    return out


def _repeats(kept: dict[str, np.ndarray], label: str, levels: np.ndarray, min_change: float) -> bool:
    """Whether ``levels`` differs from the last kept snapshot of ``label`` in fewer than ``min_change`` of its pixels; else keep it."""
    previous = kept.get(label)
    if previous is not None and previous.shape == levels.shape and np.mean(previous != levels) < min_change:
        return True
    kept[label] = levels
    return False


def _saliency_path(source: Path, file: str) -> str:
    """The published Grad-CAM heat of a map (``saliency/<name>``) relative to the data set, or '' when absent."""
    name = Path(file).name
    return f"images/saliency/{name}" if (source / "saliency" / name).is_file() else ""


def write_dataset(source: Path, out: Path, val_fraction: float = 0.15, min_change: float = 0.001) -> list[dict[str, str]]:
    """Write ``out/manifest.csv`` and the ``out/images`` link; returns the rows."""
    if not 0.0 < val_fraction < 1.0:
        raise DatasetError(f"val_fraction={val_fraction} must be in (0, 1)")
    source = source.resolve()
    rows = build_rows(source, read_source(source), val_fraction, min_change)
    out.mkdir(parents=True, exist_ok=True)
    link = out / "images"
    if link.is_symlink() or link.exists():
        if link.resolve() != source:
            raise DatasetError(f"{link} exists and does not point to {source}; remove it or choose another OUT")
    else:
        link.symlink_to(source, target_is_directory=True)
    with (out / "manifest.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.published", description=__doc__.splitlines()[0])
    parser.add_argument("source", type=Path, help="the published collection (its manifest.csv and images)")
    parser.add_argument("out", type=Path, help="the data set folder to write (manifest.csv, images link)")
    parser.add_argument("--val-fraction", type=float, default=0.15)
    parser.add_argument("--min-change", type=float, default=0.001, help="share of pixels below which a snapshot repeats the last one")
    args = parser.parse_args(argv)
    try:
        rows = write_dataset(args.source, args.out, args.val_fraction, args.min_change)
    except DatasetError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    counts: dict[tuple[str, str], int] = defaultdict(int)
    for row in rows:
        counts[(row["split"], row["label"])] += 1
    environments = {split: len({r["building"] for r in rows if r["split"] == split}) for split in ("train", "val")}
    for split in ("train", "val"):
        print(f"{split}: {environments[split]} environments, "
              + ", ".join(f"{label} {counts[(split, label)]}" for label in ("not-explored", "explored")))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
