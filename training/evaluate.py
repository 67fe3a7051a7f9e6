"""Evaluate a termination checkpoint on a labelled folder of map images (the published data-set layout).

``DIR`` holds ``EXPLORED/`` and ``NOT_EXPLORED/`` subfolders of map images, grey or RGB, any size
(brought to the model input by ``explorekit.render.load_map_image``). Prints accuracy, precision,
recall and F1 of the ``explored`` class, writes ``probabilities.csv`` (one row per image),
``confusion_matrix.png`` and ``metrics.json`` to ``out_dir``.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from explorekit.model import CLASS_NAMES, EXPLORED, NOT_EXPLORED
from explorekit.render import MapImageError
from training.labels import LABEL_RULE_VERSION
from training.metrics import binary_metrics, plot_confusion

FOLDERS = {"EXPLORED": EXPLORED, "NOT_EXPLORED": NOT_EXPLORED}
IMAGE_SUFFIXES = frozenset({".png", ".pgm", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"})


class EvaluationError(ValueError):
    """A folder, image or checkpoint that cannot be evaluated; the message says which and why."""


@dataclass(frozen=True)
class EvaluationReport:
    """Metrics of the ``explored`` class and where the per-image results were written."""

    metrics: dict[str, Any]
    probabilities_csv: Path
    confusion_png: Path


def _images(folder: Path) -> list[tuple[Path, int]]:
    if not folder.is_dir():
        raise EvaluationError(f"{folder} is not a folder; expected one with EXPLORED/ and NOT_EXPLORED/ subfolders")
    found = []
    for name, label in FOLDERS.items():
        sub = folder / name
        files = sorted(p for p in sub.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES) if sub.is_dir() else []
        found.extend((p, label) for p in files)
    if not found:
        raise EvaluationError(f"{folder} holds no map image in EXPLORED/ or NOT_EXPLORED/ ({', '.join(sorted(IMAGE_SUFFIXES))})")
    present = {label for _, label in found}
    if len(present) == 1:
        have = "EXPLORED" if EXPLORED in present else "NOT_EXPLORED"
        lack = "NOT_EXPLORED" if have == "EXPLORED" else "EXPLORED"
        raise EvaluationError(f"{folder} has images only in {have}/; {lack}/ is missing or empty, and both classes are needed")
    return found


def evaluate_termination(
    folder: str | Path,
    checkpoint: str | Path | None = None,
    out_dir: str | Path | None = None,
    *,
    label_rule_version: str | None = LABEL_RULE_VERSION,
    threshold: float = 0.5,
    batch_size: int = 16,
) -> EvaluationReport:
    """Evaluate ``checkpoint`` (``None`` → the shipped one) on ``folder``; results go to ``out_dir`` (default ``folder/evaluation``).

    ``label_rule_version``: the label rule the checkpoint must have been trained with (``None``
    accepts any). Raises ``EvaluationError`` for an empty folder, one class only, unreadable images
    (all listed) or a checkpoint from another label rule; ``explorekit.model.CheckpointError`` for
    a missing or incompatible checkpoint.
    """
    from explorekit.model import configure_torch_threads, load_checkpoint
    from training.train import predict

    folder = Path(folder)
    files = _images(folder)
    classifier = load_checkpoint(checkpoint)
    found = classifier.metadata.label_rule_version
    if label_rule_version is not None and found != label_rule_version:
        raise EvaluationError(
            f"checkpoint {classifier.path} was trained with label rule {found!r}, not {label_rule_version!r}; "
            "retrain it with `python -m training.train` or pass label_rule_version=None (--any-label-rule)"
        )
    size = classifier.input_size
    images, bad = np.zeros((len(files), size, size), dtype=np.uint8), []
    for i, (path, _) in enumerate(files):
        try:
            images[i] = classifier.load_image(path)
        except MapImageError as error:
            bad.append(str(error))
    if bad:
        raise EvaluationError(f"{len(bad)} of {len(files)} images in {folder} cannot be used:\n  " + "\n  ".join(bad[:20]))
    configure_torch_threads()
    import torch

    p = predict(classifier, images, batch_size, torch.device("cpu"))
    labels = np.array([label for _, label in files])
    metrics = binary_metrics(labels, p, threshold)
    out = Path(out_dir) if out_dir is not None else folder / "evaluation"
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "probabilities.csv"
    with csv_path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["path", "true", "p_explored", "predicted"])
        for (path, label), prob in zip(files, p):
            writer.writerow([path.relative_to(folder).as_posix(), CLASS_NAMES[label], f"{prob:.6f}", CLASS_NAMES[int(prob >= threshold)]])
    png = plot_confusion(metrics["confusion"], out / "confusion_matrix.png", f"{folder.name} (n={len(files)})")
    (out / "metrics.json").write_text(json.dumps({**metrics, "checkpoint": str(classifier.path), "threshold": threshold}, indent=2))
    return EvaluationReport(metrics, csv_path, png)


def format_report(report: EvaluationReport) -> str:
    """The printed summary: n, accuracy, precision, recall, F1 (explored), false-explored rate, output files."""
    m = report.metrics
    return (f"n={m['n']}  accuracy={m['accuracy']:.4f}  precision={m['precision']:.4f}  recall={m['recall']:.4f}  "
            f"f1={m['f1']:.4f}  false_explored_rate={m['false_explored_rate']:.4f}\n"
            f"probabilities: {report.probabilities_csv}\nconfusion matrix: {report.confusion_png}")


def main(argv: list[str] | None = None) -> int:
    """``python -m training.evaluate DIR [--checkpoint C] [--out O] [--any-label-rule]``; exit 2 on bad input."""
    parser = argparse.ArgumentParser(prog="evaluate-termination", description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="folder with EXPLORED/ and NOT_EXPLORED/ subfolders of map images")
    parser.add_argument("--checkpoint", type=Path, default=None, help="termination checkpoint (default: the shipped one)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: DIR/evaluation)")
    parser.add_argument("--any-label-rule", action="store_true", help="accept a checkpoint trained with another label rule")
    args = parser.parse_args(argv)
    from explorekit.model import CheckpointError

    try:
        report = evaluate_termination(args.folder, args.checkpoint, args.out,
                                      label_rule_version=None if args.any_label_rule else LABEL_RULE_VERSION)
    except (EvaluationError, CheckpointError) as error:
        print(f"evaluate-termination: {error}", file=sys.stderr)
        return 2
    print(format_report(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
