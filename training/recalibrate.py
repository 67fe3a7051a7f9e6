"""A checkpoint's BatchNorm statistics estimated again on training images: ``python -m training.recalibrate``.

``python -m training.recalibrate CHECKPOINT DATASET --images N --out OUT`` reads ``N`` images of
``DATASET``'s ``train`` split (evenly spaced, not augmented) at the checkpoint's input size, or at
``--input-size`` / ``--output-stride`` when given, and sets every BatchNorm's running mean and variance to
their average over those images; weights are untouched.

Two things can make the running statistics a training run leaves a poor fit for the maps a model is
judged on. Fine-tuning at batch 8 updates them with momentum 0.1, so they follow the last few dozen
augmented images; and a network read at another resolution than it was trained at sees other
activation statistics (the train-test resolution discrepancy, Touvron et al. 2019, FixRes), as when the
256 px stage 14b is read at the paper's 500 px. Re-estimating the statistics costs one forward pass per
image; on this project's published maps it has not helped yet (``training/MODEL_CARD.md``, stage 19).
The folded operating point is taken out of the head, as ``training.soup`` does; ``training.refit`` then
sets it on the val split.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch

from explorekit.nn.model import (
    CheckpointError,
    calibrate_batch_norm,
    load_checkpoint,
    read_at,
    save_checkpoint,
)
from training.data import DatasetError, load_framed_split, read_manifest
from training.operating_point import row_sources
from training.refit import stored_half
from training.train import preprocess_batch
from training.weights import trained_head

BATCH_SIZE = 16
CPU = torch.device("cpu")


def recalibrate(checkpoint: Path, dataset: Path, images: int, out: Path, sources: list[str] | None = None,
                input_size: int | None = None, output_stride: int | None = None, workers: int = 2) -> dict[str, Any]:
    """Write ``checkpoint`` with its BatchNorm statistics estimated on ``images`` train images of ``dataset`` (of
    ``sources``, all when ``None``) to ``out``, read at ``input_size`` / ``output_stride`` when given, without an
    operating point; returns the metrics recorded in it."""
    if images < 2:
        raise ValueError(f"--images {images}: BatchNorm statistics need at least 2 images")
    if out.resolve() == checkpoint.resolve():
        raise ValueError(f"--out {out} is the checkpoint itself; write the recalibrated model beside it")
    classifier = load_checkpoint(checkpoint)
    render = classifier.metadata.render or {}
    if "margin_fraction" not in render:
        raise ValueError(f"checkpoint {checkpoint} frames its maps by metres (render {render}), not as a data set's images are")
    trained_head(classifier)
    classifier = read_at(classifier, input_size, output_stride)
    rows = read_manifest(dataset)
    train_rows = [row for row in rows if row["split"] == "train"]
    available = sorted(set(row_sources(train_rows)))
    if sources:
        unknown = sorted(set(sources) - set(available))
        if unknown:
            raise ValueError(f"--sources {unknown}: the train split of {dataset} holds only {available}")
        train_rows = [row for row, source in zip(train_rows, row_sources(train_rows)) if source in sources]
    if not train_rows:
        raise DatasetError(f"data set {dataset} has no train images to estimate BatchNorm statistics on")
    split = load_framed_split(dataset, train_rows, "train", classifier.input_size, render, images, workers)
    calibrate_batch_norm(classifier.module, (preprocess_batch(classifier, split.images[start : start + BATCH_SIZE], CPU)
                                             for start in range(0, len(split.images), BATCH_SIZE)))
    metrics = {k: v for k, v in classifier.metadata.metrics.items() if k not in ("operating_point", "val", "test", "val_by_source")}
    metrics["batch_norm_recalibration"] = {
        "from": checkpoint.name, "weights_sha256": classifier.weights_sha256, "dataset": dataset.name,
        "images": len(split.images), "sources": sorted(set(row_sources(split.rows))),
        "input_size": classifier.input_size, "output_stride": classifier.metadata.output_stride,
    }
    module = classifier.module.half() if stored_half(checkpoint) else classifier.module
    save_checkpoint(out, module, replace(classifier.metadata, metrics=metrics))
    return metrics


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.recalibrate", description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("dataset", type=Path)
    parser.add_argument("--images", type=int, required=True, help="train images to average the statistics over")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--sources", nargs="+", default=None, help="the train sources to draw them from (default: all)")
    parser.add_argument("--input-size", type=int, default=None, help="read the model at this input size (default: its own)")
    parser.add_argument("--output-stride", type=int, default=None, help="and at this output stride (default: its own)")
    args = parser.parse_args(argv)
    try:
        metrics = recalibrate(args.checkpoint, args.dataset, args.images, args.out, args.sources, args.input_size, args.output_stride)
    except (CheckpointError, DatasetError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    done = metrics["batch_norm_recalibration"]
    print(f"{args.out}: BatchNorm statistics set on {done['images']} train images of {', '.join(done['sources'])} "
          f"at {done['input_size']} px, stride {done['output_stride']}; no operating point yet (python -m training.refit)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
