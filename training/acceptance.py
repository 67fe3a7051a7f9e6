"""The classifier's acceptance figures in one command, measured on data no training split saw.

``python -m training.acceptance [--checkpoint C] [--published M] [--real DIR] [--heldout DIR] [--out O]``:

- ``--published``: a ``training.published`` manifest; its ``val`` rows (environments the model was not
  trained on) give accuracy, balanced accuracy and the false-explored rate, beside the published
  classifier's own predictions of the same images (the manifest's ``published_prediction``), and the
  median Pearson correlation of our saliency with the published Grad-CAM (``training.predict``).
- ``--real``: a folder of real exploration runs (one sub-folder of ``snapshot_NN.png`` per run, in run
  order): per run the Spearman ρ between P(explored) and the snapshot order, whether the last two read
  explored and how many of the first half do.
- ``--heldout``: a labelled folder (``EXPLORED/``, ``NOT_EXPLORED/``), e.g. the held-out KTH split of a
  generated data set (``training.evaluate``); when the folder's parent holds the data set's manifest, also
  where its false-explored snapshots sit (``training.heldout_errors``). ``at_target_false_explored`` is the
  reading at the threshold that would meet the held-out false-explored target on these very snapshots: a
  ranking figure, not an operating point. The snapshots are read against their own labels, whatever
  rule the checkpoint trained on: ``label_rule`` names the set's rule (from the data set's
  ``generate_config.json``; ``null`` for a bare labelled folder) and ``checkpoint_label_rule`` the
  checkpoint's, so that a figure always says which labels it counts.

Writes ``acceptance.json`` to ``--out`` (default: a new ``outputs/acceptance/<time>``) and prints it.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr

from explorekit.nn.model import CLASS_NAMES
from explorekit.nn.model import EXPLORED as EXPLORED_INDEX
from explorekit.nn.model import NOT_EXPLORED as NOT_EXPLORED_INDEX
from training.data import label_rule
from training.heldout_errors import false_explored_breakdown
from training.operating_point import lowest_threshold
from training.predict import frame_files, new_output_dir, p_explored, saliency_agreement

EXPLORED = CLASS_NAMES[EXPLORED_INDEX]
HELDOUT_MAX_FALSE_EXPLORED = 0.03  # the held-out KTH buildings' false-explored target


def classification(truth: np.ndarray, predicted: np.ndarray) -> dict[str, float]:
    """Accuracy, balanced accuracy, recall and the share of not-explored maps called explored (booleans: explored)."""
    recall = float(np.mean(predicted[truth])) if truth.any() else float("nan")
    specificity = float(np.mean(~predicted[~truth])) if (~truth).any() else float("nan")
    return {"n": int(truth.size), "accuracy": float(np.mean(truth == predicted)),
            "balanced_accuracy": (recall + specificity) / 2, "recall": recall, "false_explored_rate": 1.0 - specificity}


def reading_at_bound(probabilities_csv: Path, max_false_explored: float = HELDOUT_MAX_FALSE_EXPLORED) -> dict[str, float]:
    """The reading of ``training.evaluate``'s ``probabilities.csv`` at the lowest P(explored) threshold that
    leaves at most ``max_false_explored`` of its not-explored maps read explored (``lowest_threshold``).

    The threshold is read off the very maps it is measured on, so this says whether the scores can meet a
    false-explored target at all and at what recall; a checkpoint decides at its own operating point, set on
    val maps.
    """
    with probabilities_csv.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    truth = np.array([row["true"] == EXPLORED for row in rows])
    p = np.array([float(row["p_explored"]) for row in rows])
    threshold = lowest_threshold(np.where(truth, EXPLORED_INDEX, NOT_EXPLORED_INDEX), p, max_false_explored)
    return {"max_false_explored": max_false_explored, "p_explored_threshold": threshold, **classification(truth, p >= threshold)}


def published_split(classifier: Any, manifest: Path, split: str = "val") -> dict[str, Any]:
    """Our figures and the published classifier's on the ``split`` rows of a ``training.published`` manifest."""
    with manifest.open(newline="") as handle:
        rows = [row for row in csv.DictReader(handle) if row["split"] == split]
    truth = np.array([row["label"] == EXPLORED for row in rows])
    p = p_explored(classifier, frame_files(classifier, [manifest.parent / row["path"] for row in rows]).images)
    theirs = np.array([row["published_prediction"] == EXPLORED for row in rows])
    return {"environments": len({row["building"] for row in rows}), "ours": classification(truth, p >= 0.5),
            "published": classification(truth, theirs)}


def real_runs(classifier: Any, folder: Path) -> dict[str, Any]:
    """Per run folder: P(explored) of each snapshot in name order, Spearman ρ with that order, last two and first half."""
    out = {}
    for run in sorted(path for path in folder.iterdir() if path.is_dir()):
        files = sorted(run.glob("*.png"))
        if len(files) < 2:
            continue
        p = p_explored(classifier, frame_files(classifier, files).images)
        explored = p >= 0.5
        out[run.name] = {"snapshots": len(files), "spearman": float(spearmanr(np.arange(len(p)), p).statistic),
                         "last_two_explored": bool(explored[-2:].all()),
                         "first_half_explored": int(explored[: len(p) // 2].sum()), "p_explored": [round(float(v), 4) for v in p]}
    return out


def measure(checkpoint: Path | None, published: Path | None, real: Path | None, heldout: Path | None, out: Path) -> dict[str, Any]:
    """Every acceptance figure whose data was given; writes ``out/acceptance.json``."""
    from explorekit.nn.model import load_checkpoint
    from training.evaluate import evaluate_termination

    classifier = load_checkpoint(checkpoint)
    report: dict[str, Any] = {"checkpoint": str(classifier.path), "weights_sha256": classifier.weights_sha256,
                              "checkpoint_label_rule": classifier.metadata.label_rule_version}
    out.mkdir(parents=True, exist_ok=True)
    if published is not None:
        report["published_val"] = published_split(classifier, published)
        agreement = saliency_agreement(published, classifier.path, out / "saliency_agreement")
        finite = np.isfinite(agreement.pearson)
        report["published_val"]["saliency"] = {"median_pearson": agreement.median_pearson, "maps_with_correlation": int(finite.sum()),
                                               "maps": int(finite.size)}
    if real is not None:
        report["real_runs"] = real_runs(classifier, real)
    if heldout is not None:
        evaluation = evaluate_termination(heldout, classifier.path, out / "heldout", label_rule_version=None)
        metrics = evaluation.metrics
        report["heldout"] = {key: metrics.get(key) for key in ("n", "accuracy", "false_explored_rate", "precision", "recall", "roc_auc")}
        rule = label_rule(heldout.parent)
        report["heldout"]["label_rule"] = None if rule is None else rule.version
        report["heldout"]["at_target_false_explored"] = reading_at_bound(evaluation.probabilities_csv)
        if (heldout.parent / "manifest.csv").is_file():
            report["heldout"]["false_explored"] = false_explored_breakdown(evaluation.probabilities_csv, heldout)
    (out / "acceptance.json").write_text(json.dumps(report, indent=2) + "\n")
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.acceptance", description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=None)
    parser.add_argument("--published", type=Path, default=None, help="a training.published manifest.csv")
    parser.add_argument("--real", type=Path, default=None, help="a folder with one sub-folder of snapshots per real run")
    parser.add_argument("--heldout", type=Path, default=None, help="a labelled folder (EXPLORED/, NOT_EXPLORED/)")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    report = measure(args.checkpoint, args.published, args.real, args.heldout, args.out or new_output_dir("acceptance"))
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
