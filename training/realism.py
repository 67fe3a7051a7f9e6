"""The realism figure of the model card: generated training snapshots beside real gmapping snapshots.

``python -m training.realism DATASET REAL_DIR OUT.png``: the top row shows generated snapshots
(varied buildings, noise and progress), the bottom row real snapshots, all as the classifier sees
them (``load_map_image`` at the given size).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from explorekit.render import load_map_image


def realism_figure(dataset: Path, real: Path, out: Path, columns: int = 5, size: int = 256) -> Path:
    """Write a 2 × ``columns`` grid: generated (evenly spread over the train manifest) over real snapshots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with (dataset / "manifest.csv").open() as handle:
        rows = [r for r in csv.DictReader(handle) if r["split"] == "train" and 0.3 < float(r["coverage"])]
    picked = [rows[i] for i in np.linspace(0, len(rows) - 1, columns).astype(int)]
    reals = sorted(real.glob("*.png"))
    reals = [reals[i] for i in np.linspace(0, len(reals) - 1, columns).astype(int)]
    fig, axes = plt.subplots(2, columns, figsize=(2.4 * columns, 5.2))
    for ax, row in zip(axes[0], picked):
        ax.imshow(load_map_image(dataset / row["path"], size), cmap="gray", vmin=0, vmax=255)
        ax.set_title(f"{row['building']}\ncov {float(row['coverage']):.2f} · {row['label']}", fontsize=7)
    for ax, path in zip(axes[1], reals):
        ax.imshow(load_map_image(path, size), cmap="gray", vmin=0, vmax=255)
        ax.set_title(f"real: {real.name}/{path.stem}", fontsize=7)
    for ax in axes.ravel():
        ax.axis("off")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="training.realism", description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path)
    parser.add_argument("real", type=Path)
    parser.add_argument("out", type=Path)
    args = parser.parse_args(argv)
    print(realism_figure(args.dataset, args.real, args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
