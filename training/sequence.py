"""P(explored) along one real exploration run: a folder of map snapshots in run order → CSV and plot.

``python -m training.sequence DIR [--checkpoint C] [--out O]``, for instance on the snapshots of the
Intel Research Lab run: P(explored) should rise along the run and the last snapshots should read as
explored.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np


def sequence_probabilities(folder: Path, checkpoint: Path | None = None) -> list[tuple[str, float]]:
    """(file name, P(explored)) for every PNG in ``folder``, in name order (the run order)."""
    from explorekit.nn.model import configure_torch_threads, load_checkpoint

    files = sorted(folder.glob("*.png"))
    if not files:
        raise ValueError(f"{folder} holds no PNG snapshot")
    configure_torch_threads()
    classifier = load_checkpoint(checkpoint)
    return [(f.name, classifier.p_explored(classifier.load_image(f))) for f in files]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="training.sequence", description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("--checkpoint", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=Path("sequence"))
    args = parser.parse_args(argv)
    rows = sequence_probabilities(args.folder, args.checkpoint)
    args.out.mkdir(parents=True, exist_ok=True)
    with (args.out / "sequence.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["snapshot", "p_explored"])
        writer.writerows((name, f"{p:.4f}") for name, p in rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 2.8))
    ax.plot(np.arange(len(rows)), [p for _, p in rows], marker="o")
    ax.axhline(0.5, color="grey", linestyle="--")
    ax.set_xticks(np.arange(len(rows)), [n.split("_")[-1].split(".")[0] for n, _ in rows], fontsize=7)
    ax.set_xlabel("snapshot (run order)")
    ax.set_ylabel("P(explored)")
    ax.set_ylim(0, 1)
    fig.tight_layout()
    fig.savefig(args.out / "sequence.png", dpi=120)
    for name, p in rows:
        print(f"{name}  {p:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
