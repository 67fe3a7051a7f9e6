"""A checkpoint's weights as the state dict a later stage starts from: ``python -m training.weights``.

``python -m training.weights CHECKPOINT --out OUT`` writes ``CHECKPOINT``'s weights in float32 with its folded
operating point taken out of the head, which is the file ``python -m training.train pretrained=OUT
pretrained_head=true`` continues from. A checkpoint stores fp16 weights with its operating point folded into
the ``explored`` bias (``training.operating_point.fold_margin``); a stage that started from those as they are
would train a head shifted by that margin, and its own operating point would then be set on top of it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import torch

from explorekit.nn.model import CheckpointError, Classifier, load_checkpoint
from training.operating_point import fold_margin


def folded_margin(classifier: Classifier) -> float:
    """The logit margin of the operating point folded into ``classifier``'s head; 0 when it has none (a soup)."""
    return float(classifier.metadata.metrics.get("operating_point", {}).get("logit_margin", 0.0))


def trained_head(classifier: Classifier) -> dict[str, torch.Tensor]:
    """Take the folded operating point out of ``classifier``'s head (in place) and return its float32 state dict."""
    fold_margin(classifier.module, -folded_margin(classifier))
    return {name: tensor.detach().float().clone() for name, tensor in classifier.module.state_dict().items()}


def export_weights(checkpoint: Path, out: Path) -> dict[str, Any]:
    """Write ``checkpoint``'s trained weights (``trained_head``) to ``out`` with ``torch.save``; returns what was
    taken out: the checkpoint's weight hash and the logit margin of its operating point.

    Raises ``ValueError`` when ``out`` is the checkpoint itself and ``CheckpointError`` for a checkpoint that
    cannot be read."""
    if out.resolve() == checkpoint.resolve():
        raise ValueError(f"--out {out} is the checkpoint itself; write the weights beside it")
    classifier = load_checkpoint(checkpoint)
    margin = folded_margin(classifier)
    state = trained_head(classifier)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(state, out)
    return {"weights_sha256": classifier.weights_sha256, "logit_margin": margin}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.weights", description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--out", type=Path, required=True, help="the state dict to write (for training.train pretrained=)")
    args = parser.parse_args(argv)
    try:
        taken = export_weights(args.checkpoint, args.out)
    except (CheckpointError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"{args.out}: the weights of {args.checkpoint} ({taken['weights_sha256'][:8]}…), "
          f"operating point (logit margin {taken['logit_margin']:+.4f}) taken out of the head")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
