"""Several data sets trained on as one: ``python -m training.combine OUT DATASET [DATASET ...]``.

Writes ``OUT/manifest.csv`` with every row of every ``DATASET/manifest.csv``, its ``path`` (and
``saliency``, ``missing``) rewritten relative to ``OUT`` so no image is copied, its ``source`` set to the data set's
folder name, and ``building`` prefixed with it where two data sets name the same building (so
episode balancing and the split check never merge two buildings). The label rule of the data sets
(``generate_config.json``) must agree; it is written to ``OUT``. Splits are kept as they are, so the
combined validation split holds only environments that no combined training split holds.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from pathlib import Path

from training.data import DatasetError, generation_config, read_manifest

PATH_COLUMNS = ("path", "saliency", "missing")


def _label_rule(datasets: list[Path]) -> dict[str, object]:
    rules = {str(d): generation_config(d).get("labels") for d in datasets}
    known = {json.dumps(rule, sort_keys=True) for rule in rules.values() if rule is not None}
    if len(known) > 1:
        raise DatasetError(f"data sets label their snapshots by different rules and cannot be combined: {rules}")
    return json.loads(known.pop()) if known else {}


def combine(out: Path, datasets: list[Path]) -> Path:
    """``OUT/manifest.csv`` holding the rows of ``datasets``; returns its path."""
    if not datasets:
        raise DatasetError("combine needs at least one data set")
    names = [d.resolve().name for d in datasets]
    if len(set(names)) != len(names):
        raise DatasetError(f"data sets must have distinct folder names to be told apart, got {names}")
    out.mkdir(parents=True, exist_ok=True)
    per_set = {d: read_manifest(d) for d in datasets}
    buildings = [{r["building"] for r in rows} for rows in per_set.values()]
    shared = set().union(*[a & b for i, a in enumerate(buildings) for b in buildings[i + 1 :]])
    rows: list[dict[str, str]] = []
    for dataset, name in zip(datasets, names):
        prefix = os.path.relpath(dataset.resolve(), out.resolve())
        for row in per_set[dataset]:
            row = dict(row, source=name)
            for column in PATH_COLUMNS:
                if row.get(column):
                    row[column] = f"{prefix}/{row[column]}"
            if row["building"] in shared:
                row["building"] = f"{name}:{row['building']}"
            rows.append(row)
    fields = list(dict.fromkeys(key for row in rows for key in row))
    manifest = out / "manifest.csv"
    with manifest.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields, restval="")
        writer.writeheader()
        writer.writerows(rows)
    (out / "generate_config.json").write_text(json.dumps({"labels": _label_rule(datasets), "combined": names}, indent=2))
    return manifest


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.combine", description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("datasets", type=Path, nargs="+")
    args = parser.parse_args(argv)
    try:
        manifest = combine(args.out, args.datasets)
    except DatasetError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    rows = read_manifest(args.out)
    counts = {split: sum(r["split"] == split for r in rows) for split in ("train", "val", "test")}
    print(f"{manifest}: {len(rows)} rows ({', '.join(f'{k} {v}' for k, v in counts.items())})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
