"""The published KTH + MIT maps as a training data set: split by environment, near-duplicates dropped from train only."""

from __future__ import annotations

import csv
import json
from collections import Counter
from pathlib import Path

import pytest

from training.combine import combine
from training.data import DatasetError, load_split, read_manifest
from training.published import write_dataset

SOURCE = Path(__file__).resolve().parents[2] / "shared" / "maps" / "published_kth_mit"
pytestmark = pytest.mark.skipif(not (SOURCE / "manifest.csv").is_file(), reason=f"the published collection is not at {SOURCE}")


def test_environments_stay_in_one_split_and_val_keeps_every_snapshot(tmp_path) -> None:
    rows = write_dataset(SOURCE, tmp_path / "published")
    with (SOURCE / "manifest.csv").open(newline="") as handle:
        source = list(csv.DictReader(handle))
    splits = {}
    for row in rows:
        assert splits.setdefault(row["building"], row["split"]) == row["split"]
    val_environments = {e for e, split in splits.items() if split == "val"}
    assert 0.05 < len(val_environments) / len(splits) < 0.3
    assert sum(r["split"] == "val" for r in rows) == sum(r["environment"] in val_environments for r in source)
    train_source = sum(r["environment"] not in val_environments for r in source)
    assert 0 < sum(r["split"] == "train" for r in rows) < train_source  # near-duplicates dropped
    assert Counter(r["label"] for r in rows if r["split"] == "train").keys() == {"explored", "not-explored"}
    first = rows[0]
    assert (tmp_path / "published" / first["path"]).is_file() and (tmp_path / "published" / first["saliency"]).is_file()
    assert write_dataset(SOURCE, tmp_path / "published") == rows  # the same split on a second run


def test_a_folder_without_the_collection_manifest_is_named(tmp_path) -> None:
    with pytest.raises(DatasetError, match="has no manifest.csv"):
        write_dataset(tmp_path, tmp_path / "out")


def test_combined_data_sets_read_as_one_with_their_buildings_kept_apart(tmp_path) -> None:
    first = write_dataset(SOURCE, tmp_path / "a")
    write_dataset(SOURCE, tmp_path / "b")
    (tmp_path / "b" / "generate_config.json").write_text(json.dumps({"labels": {"max_missing_fraction": 0.02}}))
    combine(tmp_path / "both", [tmp_path / "a", tmp_path / "b"])
    rows = read_manifest(tmp_path / "both")
    assert len(rows) == 2 * len(first)
    assert {r["source"] for r in rows} == {"a", "b"}
    assert len({r["building"] for r in rows}) == 2 * len({r["building"] for r in first})
    one_each = [next(r for r in rows if r["source"] == name and r["split"] == "train") for name in ("a", "b")]
    train = load_split(tmp_path / "both", one_each, "train", 64, heat=True)
    assert train.images.shape == (2, 64, 64) and all(heat.any() for heat in train.heat)
    (tmp_path / "a" / "generate_config.json").write_text(json.dumps({"labels": {"max_missing_fraction": 0.05}}))
    with pytest.raises(DatasetError, match="different rules"):
        combine(tmp_path / "again", [tmp_path / "a", tmp_path / "b"])
