"""Evaluate a termination checkpoint on a labelled folder of map images (the published data-set layout).

``DIR`` holds ``EXPLORED/`` and ``NOT_EXPLORED/`` subfolders of map images, grey or RGB, any size
(framed as the model input by ``Classifier.frame``). Prints accuracy, precision, recall and F1 of the
``explored`` class, the share of maps called explored and the confusion counts, and writes
``probabilities.csv`` (one row per image), ``confusion_matrix.png`` and ``metrics.json`` to ``out_dir``
(default: a new ``outputs/evaluate-termination/<time>``). A folder with one class only is evaluated
too: the figures that need the other class are ``None`` and listed in ``not_computable``.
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

from explorekit.nn.model import CLASS_NAMES, EXPLORED, NOT_EXPLORED
from training.labels import LABEL_RULE_VERSION
from training.metrics import binary_metrics, plot_confusion
from training.predict import IMAGE_SUFFIXES, TerminationInputError, frame_files, new_output_dir, p_explored

FOLDERS = {"EXPLORED": EXPLORED, "NOT_EXPLORED": NOT_EXPLORED}
NEEDS_BOTH_CLASSES = ("precision", "f1", "roc_auc", "average_precision")
NEEDS_CLASS = {EXPLORED: "recall", NOT_EXPLORED: "false_explored_rate"}

# The error of both termination commands: a folder, image or checkpoint that cannot be evaluated.
EvaluationError = TerminationInputError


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
    return found


def reportable_metrics(metrics: dict[str, Any], labels: np.ndarray) -> dict[str, Any]:
    """``binary_metrics`` plus the share of maps called explored, with what ``labels`` cannot give set to ``None``.

    One class alone cannot give precision, F1, ROC AUC or average precision (with explored maps
    only every explored call is right; with not-explored maps only none is), nor recall without
    explored maps or the false-explored rate without not-explored ones. ``not_computable`` maps each
    such figure to the images it would need; it is empty when both classes are there.
    """
    (_, fp), (_, tp) = metrics["confusion"]
    out = {**metrics, "share_called_explored": (tp + fp) / max(1, metrics["n"]), "not_computable": {}}
    present = set(labels.tolist())
    if len(present) == 2:
        return out
    missing = NOT_EXPLORED if EXPLORED in present else EXPLORED
    folder = {label: name for name, label in FOLDERS.items()}[missing]
    for name in (*NEEDS_BOTH_CLASSES, NEEDS_CLASS[missing]):
        out[name] = None
        out["not_computable"][name] = f"{folder}/ images"
    return out


def evaluate_termination(
    folder: str | Path,
    checkpoint: str | Path | None = None,
    out_dir: str | Path | None = None,
    *,
    label_rule_version: str | None = LABEL_RULE_VERSION,
    threshold: float = 0.5,
    batch_size: int = 16,
) -> EvaluationReport:
    """Evaluate ``checkpoint`` (``None`` → the shipped one) on ``folder``; results go to ``out_dir`` (default ``new_output_dir``).

    ``label_rule_version``: the label rule the checkpoint must have been trained with (``None``
    accepts any). Raises ``EvaluationError`` for an empty folder, unreadable images (all listed) or
    a checkpoint from another label rule; ``explorekit.nn.model.CheckpointError`` for a missing or
    incompatible checkpoint.
    """
    from explorekit.nn.model import load_checkpoint

    folder = Path(folder)
    files = _images(folder)
    classifier = load_checkpoint(checkpoint)
    found = classifier.metadata.label_rule_version
    if label_rule_version is not None and found != label_rule_version:
        raise EvaluationError(
            f"checkpoint {classifier.path} was trained with label rule {found!r}, not {label_rule_version!r}; "
            "retrain it with `python -m training.train` or pass label_rule_version=None (--any-label-rule)"
        )
    p = p_explored(classifier, frame_files(classifier, [path for path, _ in files]).images, batch_size)
    labels = np.array([label for _, label in files])
    metrics = reportable_metrics(binary_metrics(labels, p, threshold), labels)
    out = Path(out_dir) if out_dir is not None else new_output_dir("evaluate-termination")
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
    """The printed summary: n, the figures computed, the confusion counts, what could not be computed, output files."""
    m = report.metrics
    names = ("accuracy", "precision", "recall", "f1", "false_explored_rate", "share_called_explored")
    figures = "  ".join(f"{name}={m[name]:.4f}" for name in names if m[name] is not None)
    (tn, fp), (fn, tp) = m["confusion"]
    lines = [f"n={m['n']}  {figures}", f"confusion: tn={tn} fp={fp} fn={fn} tp={tp} (positive = explored)"]
    if m["not_computable"]:
        needs = sorted(set(m["not_computable"].values()))
        lines.append(f"cannot compute {', '.join(m['not_computable'])}: the folder has no {' or '.join(needs)}")
    return "\n".join([*lines, f"probabilities: {report.probabilities_csv}", f"confusion matrix: {report.confusion_png}"])


def main(argv: list[str] | None = None) -> int:
    """``python -m training.evaluate DIR [--checkpoint C] [--out O] [--any-label-rule]``; exit 2 on bad input."""
    parser = argparse.ArgumentParser(prog="evaluate-termination", description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="folder with EXPLORED/ and NOT_EXPLORED/ subfolders of map images")
    parser.add_argument("--checkpoint", type=Path, default=None, help="termination checkpoint (default: the shipped one)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: a new outputs/evaluate-termination/<time>)")
    parser.add_argument("--any-label-rule", action="store_true", help="accept a checkpoint trained with another label rule")
    args = parser.parse_args(argv)
    from explorekit.nn.model import CheckpointError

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
