"""Write the measured results into ``training/MODEL_CARD.md``, between its ``results`` markers.

``python -m training.card RUN_DIR [--checkpoint C]`` reads what the real run left: the checkpoint's
metadata (data summary, validation and test metrics, history), ``RUN_DIR/heldout_kth/metrics.json``
from ``training.evaluate`` and ``RUN_DIR/intel/sequence.csv`` from ``training.sequence``. The card
then only ever shows numbers that were measured.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
from pathlib import Path

CARD = Path(__file__).resolve().parent / "MODEL_CARD.md"
FIGURES = {  # run-folder figure → its committed name under training/figures/
    "heldout_kth/confusion_matrix.png": "heldout_confusion.png",
    "intel/sequence.png": "intel_sequence.png",
    "curves.png": "training_curves.png",
    "test_roc.png": "heldout_roc.png",
    "test_pr.png": "heldout_pr.png",
}
START, END = "<!-- results:start -->", "<!-- results:end -->"
DATA_START, DATA_END = "<!-- dataset:start -->", "<!-- dataset:end -->"


def _sources(point: dict) -> str:
    """Each source's own threshold, when the operating point was set per source."""
    per_source = point.get("source_thresholds") or {}
    return f" ({', '.join(f'{name}: {t:.3f}' for name, t in per_source.items())})" if per_source else ""


def _row(name: str, m: dict) -> str:
    return (f"| {name} | {m['n']} | {m['accuracy']:.3f} | {m['precision']:.3f} | {m['recall']:.3f} | {m['f1']:.3f} | "
            f"{m['false_explored_rate']:.3f} | {m.get('roc_auc', float('nan')):.3f} |")


def results_markdown(run_dir: Path, checkpoint: Path | None) -> str:
    """The results section: metric table, confusion matrix, training history, Intel sequence."""
    from explorekit.nn.model import load_checkpoint

    meta = load_checkpoint(checkpoint).metadata
    metrics = meta.metrics
    lines = [f"Checkpoint: input {meta.input_size}×{meta.input_size}, label rule `{meta.label_rule_version}`, "
             f"{metrics['steps']} steps in {metrics['epochs']} epochs, input encoding `{meta.encoding}`.", "",
             "| split | n | accuracy | precision (explored) | recall (explored) | F1 (explored) | false-explored rate | ROC AUC |",
             "|---|---|---|---|---|---|---|---|"]
    if "val" in metrics:
        val = (meta.training_data.get("splits") or {}).get("val", {})
        kth = ", ".join(val.get("kth_buildings", [])) or "none"
        lines.append(_row(f"val ({val.get('buildings', '?')} buildings; KTH: {kth})", metrics["val"]))
    heldout = run_dir / "heldout_kth" / "metrics.json"
    if heldout.is_file():
        held = json.loads(heldout.read_text())
        lines.append(_row("**held-out KTH (test)**", held))
        (tn, fp), (fn, tp) = held["confusion"]
        lines += ["", f"Held-out confusion matrix (rows true, columns predicted): not-explored → {tn} / {fp}, "
                      f"explored → {fn} / {tp}. Figure: `training/figures/heldout_confusion.png`."]
    point = metrics.get("operating_point")
    if point:
        lines += ["", f"Operating point (`training.operating_point`): the trained head's P(explored) ≥ {point['val_threshold']:.3f}, "
                      f"the lowest threshold at which at most {point['max_val_false_explored']:.1%} of the val not-explored maps "
                      f"of each source{_sources(point)} read as explored, folded into the head's bias "
                      f"(logit shift {point['logit_margin']:.2f}); "
                      "every metric here is at P(explored) ≥ 0.5 of the folded head."]
    lines += ["", "Training history (per epoch):", "", "| epoch | step | train loss | train acc | val loss | val acc |",
              "|---|---|---|---|---|---|"]
    for h in metrics["history"]:
        lines.append(f"| {h['epoch']} | {h['step']} | {h['train_loss']:.3f} | {h['train_accuracy']:.3f} | {h['val_loss']:.3f} "
                     f"| {h['val_accuracy']:.3f} |")
    sequence = run_dir / "intel" / "sequence.csv"
    if sequence.is_file():
        with sequence.open() as handle:
            rows = list(csv.DictReader(handle))
        values = " ".join(f"{float(r['p_explored']):.2f}" for r in rows)
        lines += ["", f"Intel real sequence, P(explored) for snapshots {rows[0]['snapshot']} … {rows[-1]['snapshot']} in run order:",
                  "", f"`{values}`", "", "Plot: `training/figures/intel_sequence.png`."]
    return "\n".join(lines)


def dataset_markdown(manifest: Path) -> str:
    """Images per split and label, buildings per split, and the label branches, from the manifest."""
    with manifest.open() as handle:
        rows = list(csv.DictReader(handle))
    lines = ["| split | buildings | episodes | images | explored | not-explored |", "|---|---|---|---|---|---|"]
    for split in ("train", "val", "test"):
        part = [r for r in rows if r["split"] == split]
        episodes = {(r["building"], r["run"]) for r in part}
        kth = sorted({r["building"] for r in part if r["building"].startswith("kth")})
        explored = sum(r["label"] == "explored" for r in part)
        lines.append(f"| {split} | {len({r['building'] for r in part})} ({len(kth)} KTH: {', '.join(kth) or '–'}) | "
                     f"{len(episodes)} | {len(part)} | {explored} | {len(part) - explored} |")
    branches: dict[str, int] = {}
    for r in rows:
        branches[r["branch"]] = branches.get(r["branch"], 0) + 1
    lines += ["", "Label branches over all splits: " + ", ".join(f"{k} {v}" for k, v in sorted(branches.items())) + "."]
    return "\n".join(lines)


def _replace_block(text: str, start: str, end: str, body: str, card: Path) -> str:
    if start not in text or end not in text:
        raise ValueError(f"{card} has no {start} … {end} block")
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{start}\n{body}\n{end}{tail}"


def update_card(run_dir: Path, checkpoint: Path | None = None, card: Path = CARD,
                manifest: Path = Path("datasets/termination/manifest.csv")) -> Path:
    """Fill the dataset block (from ``manifest``) and the results block (from the run) of ``card``, and copy the run's figures beside it."""
    figures = card.parent / "figures"
    figures.mkdir(exist_ok=True)
    for source, name in FIGURES.items():
        if (run_dir / source).is_file():
            shutil.copyfile(run_dir / source, figures / name)
    text = _replace_block(card.read_text(), DATA_START, DATA_END, dataset_markdown(manifest), card)
    card.write_text(_replace_block(text, START, END, results_markdown(run_dir, checkpoint), card))
    return card


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="training.card", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--checkpoint", type=Path, default=None)
    args = parser.parse_args(argv)
    print(update_card(args.run_dir, args.checkpoint))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
