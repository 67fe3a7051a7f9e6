"""``python -m training.soup A B [--weight W] --out O``: the weight average of two checkpoints of one lineage.

Continuing stage 10 on a recipe that weighs one val source more trades the other away (stage 13 of
``training/MODEL_CARD.md``: the simulated buildings read better, the published maps worse). Two models
fine-tuned from the same weights can be averaged in weight space (a "model soup", Wortsman et al. 2022;
WiSE-FT, Wortsman et al. 2022): the average often keeps what each end does well, at the inference cost
of one model. Each checkpoint's folded operating point (``training.operating_point.fold_margin``) is
taken out of its head first, so that the heads average as trained; the soup is written without an
operating point, which ``training.refit`` then sets. Batch-norm running statistics average the same way.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from explorekit.nn.model import CheckpointError, Classifier, load_checkpoint, read_at, save_checkpoint
from explorekit.nn.render import render_options
from training.weights import trained_head

# Metadata that must agree once both are read at the requested size and stride: a soup of models that
# encode, frame or label their input differently has no meaning.
SAME_INPUT = ("architecture", "input_size", "class_names", "label_rule_version", "normalisation", "render", "encoding",
              "output_stride")


def _input(classifier: Classifier, key: str) -> Any:
    """One ``SAME_INPUT`` key of ``classifier``'s metadata; ``render`` as the options it renders with, defaults filled in,
    so a checkpoint that names a default (``speck_fraction`` 0) reads its input as one that leaves it out."""
    value = getattr(classifier.metadata, key)
    return render_options(value) if key == "render" else value


def soup(first: Path, second: Path, weight: float, out: Path, input_size: int | None = None,
         output_stride: int | None = None) -> dict[str, Any]:
    """Write ``weight`` · ``first`` + (1 − ``weight``) · ``second`` to ``out`` (``first``'s metadata, no operating
    point, the soup recorded in its metrics); returns those metrics. Raises ``ValueError`` naming what differs.

    The soup's ``training_data`` lists both inputs' own, each with its weight hash and share, so that a soup
    of models trained on different data names every data set its weights have seen.

    With ``input_size`` and ``output_stride`` both checkpoints are read there first (``read_at``), so two
    fine-tunes of one lineage at different resolutions (a 256 px stride-16 stage and its 500 px stride-32
    continuation) average into a model read at a third; the weights have the same shapes at every reading."""
    if not 0.0 <= weight <= 1.0:
        raise ValueError(f"--weight {weight} must be in [0, 1] (the share of the first checkpoint)")
    if out.resolve() in (first.resolve(), second.resolve()):
        raise ValueError(f"--out {out} is one of the checkpoints averaged; write the soup beside them")
    a, b = (read_at(load_checkpoint(path), input_size, output_stride) for path in (first, second))
    differ = [key for key in SAME_INPUT if _input(a, key) != _input(b, key)]
    if differ:
        raise ValueError(f"{first} and {second} differ in {', '.join(differ)}: "
                         + "; ".join(f"{key} {_input(a, key)!r} vs {_input(b, key)!r}" for key in differ))
    sa, sb = trained_head(a), trained_head(b)
    mismatched = sorted(name for name in sa.keys() | sb.keys() if name not in sa or name not in sb or sa[name].shape != sb[name].shape)
    if mismatched:
        raise ValueError(f"{first} and {second} hold different tensors: {mismatched[:5]}")
    a.module.load_state_dict({name: weight * sa[name] + (1.0 - weight) * sb[name] for name in sa})
    inputs = ((first, a, weight), (second, b, 1.0 - weight))
    metrics = {"soup": {"checkpoints": [{"path": path.name, "weights_sha256": c.weights_sha256, "share": share}
                                        for path, c, share in inputs]}}
    training_data = {"soup": [{"weights_sha256": c.weights_sha256, "share": share, "training_data": c.metadata.training_data}
                              for _, c, share in inputs]}
    save_checkpoint(out, a.module.half(), replace(a.metadata, metrics=metrics, training_data=training_data))
    return metrics


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.soup", description=__doc__.splitlines()[0])
    parser.add_argument("first", type=Path)
    parser.add_argument("second", type=Path)
    parser.add_argument("--weight", type=float, default=0.5, help="the share of the first checkpoint (default 0.5)")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--input-size", type=int, default=None, help="read both checkpoints at this input size (default: their own)")
    parser.add_argument("--output-stride", type=int, default=None, help="and at this output stride (default: their own)")
    args = parser.parse_args(argv)
    try:
        metrics = soup(args.first, args.second, args.weight, args.out, args.input_size, args.output_stride)
    except (CheckpointError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    shares = ", ".join(f"{c['path']} ({c['weights_sha256'][:8]}…) × {c['share']:g}" for c in metrics["soup"]["checkpoints"])
    print(f"{args.out}: {shares}; no operating point yet (python -m training.refit)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
