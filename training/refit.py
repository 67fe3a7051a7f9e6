"""A trained checkpoint's operating point set again, without training: ``python -m training.refit``.

``python -m training.refit CHECKPOINT DATASET --max-val-false-explored B --out OUT`` scores the ``val``
split of ``DATASET`` with ``CHECKPOINT``, finds the lowest threshold that keeps every source's
false-explored share within ``B`` (``training.operating_point.strictest_threshold``; ``--sources`` names
the ones that set it, e.g. only the real gmapping maps of a combined data set), folds it into the
head on top of the one training folded, and writes ``OUT`` with the val (and test, when the data set has
one) metrics at the new point. So a bound or a per-source rule can be tried on a checkpoint in the
minutes an inference pass takes, not the hours of a training run. The data set must be the one the
checkpoint was validated on (its val split holds no environment that training saw).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from explorekit.nn.model import CheckpointError, load_checkpoint, save_checkpoint
from explorekit.nn.specks import check_speck_fraction
from training.data import DatasetError, SplitData, load_framed_split, read_manifest
from training.metrics import binary_metrics
from training.operating_point import fold_margin, row_sources, strictest_threshold
from training.train import logits, predict
from training.weights import folded_margin

BATCH_SIZE = 16
CPU = torch.device("cpu")


def refit(checkpoint: Path, dataset: Path, max_val_false_explored: float, out: Path, sources: list[str] | None = None,
          workers: int = 2, speck_fraction: float | None = None) -> dict[str, Any]:
    """Write ``checkpoint`` with its operating point set on ``dataset``'s val split (its ``sources``, all when
    ``None``) to ``out``; returns the new metrics, with the val metrics of every source.

    ``speck_fraction`` (when given) replaces the checkpoint's own (``explorekit.nn.specks``): the maps are
    read with it, and ``out`` reads every map with it.
    """
    if not 0.0 <= max_val_false_explored <= 1.0:
        raise ValueError(f"max_val_false_explored={max_val_false_explored} must be in [0, 1]")
    if out.resolve() == checkpoint.resolve():
        raise ValueError(f"--out {out} is the checkpoint itself; write the refitted model beside it")
    classifier = load_checkpoint(checkpoint)
    meta, rows = classifier.metadata, read_manifest(dataset)
    render = dict(meta.render or {})
    if speck_fraction is not None:
        check_speck_fraction("--speck-fraction", speck_fraction)
        render["speck_fraction"] = speck_fraction
        meta = replace(meta, render=render)
    if "margin_fraction" not in render:
        raise ValueError(f"checkpoint {checkpoint} frames its maps by metres (render {render}), not as a data set's images are")

    def split(name: str) -> SplitData:
        return load_framed_split(dataset, rows, name, meta.input_size, render, workers=workers)

    val = split("val")
    sources_of_rows = np.array(row_sources(val.rows))
    chosen = np.isin(sources_of_rows, sources) if sources else np.ones(len(sources_of_rows), dtype=bool)
    if not chosen.any():
        raise ValueError(f"--sources {sources}: the val split of {dataset} holds only {sorted(set(sources_of_rows.tolist()))}")
    z = logits(classifier, val.images, BATCH_SIZE, CPU)
    margin, per_source = strictest_threshold(val.labels[chosen], (z[:, 1] - z[:, 0]).numpy()[chosen],
                                             sources_of_rows[chosen].tolist(), max_val_false_explored)
    fold_margin(classifier.module, margin)
    folded = folded_margin(classifier)
    metrics = {k: v for k, v in meta.metrics.items() if k not in ("val", "test", "val_by_source")}
    metrics["operating_point"] = {
        "max_val_false_explored": max_val_false_explored, "logit_margin": folded + margin,
        "val_threshold": float(torch.sigmoid(torch.tensor(folded + margin))),
        "source_thresholds": {name: float(torch.sigmoid(torch.tensor(folded + m))) for name, m in per_source.items()},
        "refit_on": dataset.name, "sources": sorted(per_source),
    }
    p_val = predict(classifier, val.images, BATCH_SIZE, CPU)
    metrics["val"] = binary_metrics(val.labels, p_val)
    metrics["val_by_source"] = {source: binary_metrics(val.labels[sources_of_rows == source], p_val[sources_of_rows == source])
                                for source in dict.fromkeys(sources_of_rows.tolist())}
    test = split("test")
    if len(test.labels):
        metrics["test"] = binary_metrics(test.labels, predict(classifier, test.images, BATCH_SIZE, CPU))
    half = stored_half(checkpoint)
    save_checkpoint(out, classifier.module.half() if half else classifier.module, replace(meta, metrics=metrics))
    return metrics


def stored_half(checkpoint: Path) -> bool:
    """Whether ``checkpoint`` stores its weights as fp16, so that a model derived from it is written the same way."""
    state = torch.load(checkpoint, map_location="cpu", weights_only=True)["state_dict"]
    return any(t.dtype == torch.float16 for t in state.values())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.refit", description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("dataset", type=Path)
    parser.add_argument("--max-val-false-explored", type=float, required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--sources", nargs="+", default=None, help="the val sources that set the threshold (default: all)")
    parser.add_argument("--speck-fraction", type=float, default=None,
                        help="read maps with this speck fraction instead of the checkpoint's (explorekit.nn.specks)")
    args = parser.parse_args(argv)
    try:
        metrics = refit(args.checkpoint, args.dataset, args.max_val_false_explored, args.out, args.sources,
                        speck_fraction=args.speck_fraction)
    except (CheckpointError, DatasetError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    point, val = metrics["operating_point"], metrics["val"]
    print(
        f"{args.out}: P(explored) >= {point['val_threshold']:.3f} of the trained head "
        f"(per source {', '.join(f'{k} {v:.3f}' for k, v in point['source_thresholds'].items())}); "
        f"val n={val['n']} accuracy={val['accuracy']:.4f} false_explored_rate={val['false_explored_rate']:.4f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
