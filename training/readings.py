"""Which reading (input size, output stride) of a checkpoint to start a fine-tune from, measured in minutes.

``python -m training.readings CHECKPOINT ... --at SIZE:STRIDE ... --manifest M [--real DIR] [--out F]``

A B1's weights have the same shapes at every input size and output stride (``explorekit.nn.model.read_at``),
so a model trained at one resolution can be read at another (FixRes) and a soup of two resolutions
(``training.soup --input-size``) at a third. A fine-tune at 384 or 500 px costs an hour on a 2-core CPU;
this measures a reading in a minute or two, without training or episodes:

- on the manifest's ``val`` rows: ROC AUC, and accuracy and false-explored rate at the lowest threshold
  whose false-explored rate there is at most ``--max-false-explored`` (the operating point ``training.refit``
  sets on the same maps, so the accuracy is that of a refit model on its own calibration maps);
- on each real run: the Spearman ρ between P(explored) and the snapshot order (``training.acceptance``).

Prints one JSON object per checkpoint and reading, and writes them to ``--out`` as JSON lines when given.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from explorekit.nn.model import CLASS_NAMES, CheckpointError, Classifier, load_checkpoint, read_at
from training.acceptance import real_runs
from training.metrics import binary_metrics
from training.operating_point import lowest_threshold
from training.predict import frame_files, p_explored


def parse_reading(text: str) -> tuple[int, int]:
    """``SIZE:STRIDE`` → (input size, output stride); ``ValueError`` naming the text otherwise."""
    size, sep, stride = text.partition(":")
    if not sep or not size.isdigit() or not stride.isdigit():
        raise ValueError(f"--at {text!r} is not SIZE:STRIDE, e.g. 384:16")
    return int(size), int(stride)


def val_maps(manifest: Path) -> tuple[list[Path], np.ndarray]:
    """The ``val`` rows' image paths and class indices; ``ValueError`` when there are none of either class."""
    with manifest.open(newline="") as handle:
        rows = [row for row in csv.DictReader(handle) if row.get("split") == "val"]
    unknown = sorted({row.get("label") for row in rows} - set(CLASS_NAMES), key=str)
    if unknown:
        raise ValueError(f"{manifest}: val labels {unknown} are not {list(CLASS_NAMES)}")
    labels = np.array([CLASS_NAMES.index(row["label"]) for row in rows], dtype=int)
    if len(set(labels.tolist())) < 2:
        raise ValueError(f"{manifest} needs val rows of both classes, has {len(rows)} rows of {sorted(set(labels.tolist()))}")
    return [manifest.parent / row["path"] for row in rows], labels


def measure_reading(classifier: Classifier, size: int, stride: int, paths: list[Path], labels: np.ndarray,
                    real: Path | None, max_false_explored: float) -> dict[str, Any]:
    """``classifier`` read at ``size`` / ``stride``: the val figures at its val operating point and each real run's ρ."""
    read = read_at(classifier, size, stride)
    p = p_explored(read, frame_files(read, paths).images)
    figures = binary_metrics(labels, p, lowest_threshold(labels, p, max_false_explored))
    out: dict[str, Any] = {"weights_sha256": classifier.weights_sha256, "input_size": size, "output_stride": stride,
                           "cam_grid": read.cam_grid,
                           "val": {key: figures[key] for key in ("n", "roc_auc", "accuracy", "false_explored_rate")}}
    if real is not None:
        out["real_runs_spearman"] = {run: round(result["spearman"], 4) for run, result in real_runs(read, real).items()}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.readings", description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", type=Path, nargs="+")
    parser.add_argument("--at", nargs="+", required=True, help="readings SIZE:STRIDE, e.g. 256:16 384:16 500:32")
    parser.add_argument("--manifest", type=Path, required=True, help="a manifest.csv with val rows (training.published, training.combine)")
    parser.add_argument("--real", type=Path, default=None, help="a folder with one sub-folder of snapshots per real run")
    parser.add_argument("--max-false-explored", type=float, default=0.03)
    parser.add_argument("--out", type=Path, default=None, help="append the JSON lines here")
    args = parser.parse_args(argv)
    try:
        readings = [parse_reading(text) for text in args.at]
        if not args.manifest.is_file():
            raise ValueError(f"--manifest {args.manifest} is not a file")
        if args.real is not None and not args.real.is_dir():
            raise ValueError(f"--real {args.real} is not a folder")
        paths, labels = val_maps(args.manifest)
        for checkpoint in args.checkpoints:
            classifier = load_checkpoint(checkpoint)
            for size, stride in readings:
                figures = measure_reading(classifier, size, stride, paths, labels, args.real, args.max_false_explored)
                line = json.dumps({"checkpoint": str(checkpoint), **figures})
                print(line, flush=True)
                if args.out is not None:
                    with args.out.open("a") as handle:
                        handle.write(line + "\n")
    except (CheckpointError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
