"""How real our training snapshots look: figures and numbers against real gmapping snapshots.

``python -m training.realism DATASET REAL_DIR OUT.png``: the figure of the model card; the top row shows
generated snapshots (varied buildings, noise and progress), the bottom row real snapshots, all as the
classifier sees them (``load_map_image`` at the given size).

``python -m training.realism compare --real REAL_ROOT --generated NAME=DATASET [NAME=DATASET ...] --out DIR``:
the realism statistics (``image_stats``) of the real snapshots (every ``*.png`` under ``REAL_ROOT``, at
``REAL_METRES_PER_PIXEL``) and of each generated data set (its manifest's snapshots, which must be in the
``published`` image format so that their metres per pixel are known), written as ``realism.json`` and
``realism.md``, and a side-by-side figure ``realism_slam.png``. The data sets of the model card's table
come from ``training.generate`` (generate_tiny with ``dataset_dir=…``, ``image_format=published``,
``image_size=500``, ``min_final_coverage=0.0``, a short ``max_time_s`` and, for the second set, non-zero
``realism.slam_*`` and ``realism.clutter_per_100m2`` ranges). Never train on the real snapshots.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from explorekit.engine.maps import load_map_server
from explorekit.nn.render import FREE_GREY, OCCUPIED_GREY, UNKNOWN_GREY, frame_map_image, load_map_image, read_map_image, snap_levels

REAL_METRES_PER_PIXEL = 0.05  # the real snapshots of ../shared/maps/real_sequences
FRAMED_SIZE = 256
SPECK_MAX_M2 = 1.0  # an enclosed unknown component up to this area is a speck; a larger one is an unseen room
HISTOGRAM_BINS = 16
PUBLISHED_MARGIN_FRACTION = 0.25  # the margin ``training.generate`` renders published snapshots with
# The statistics of the table, in its order: key, heading and number format.
TABLE = (
    ("images", "images", "{:.0f}"),
    ("raw_grey_levels", "raw grey levels", "{:.1f}"),
    ("raw_intermediate_share", "raw pixels between levels", "{:.4f}"),
    ("raw_occupied_share_of_known", "raw occupied / known", "{:.4f}"),
    ("framed_occupied", "framed occupied", "{:.4f}"),
    ("framed_free", "framed free", "{:.4f}"),
    ("framed_unknown", "framed unknown", "{:.4f}"),
    ("framed_wall_run_median_px", "framed wall run median (px)", "{:.2f}"),
    ("framed_wall_run_single_share", "framed wall runs of 1 px", "{:.3f}"),
    ("raw_wall_run_median_m", "raw wall run median (m)", "{:.3f}"),
    ("raw_wall_run_mean_m", "raw wall run mean (m)", "{:.3f}"),
    ("specks_per_m2_free", "raw unknown specks per m² free", "{:.4f}"),
    ("framed_specks_per_m2_free", "framed unknown specks per m² free", "{:.4f}"),
)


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


def wall_runs(levels: np.ndarray) -> np.ndarray:
    """Lengths (pixels) of the runs of occupied pixels along every row and every column of a snapped image.

    Across a wall a run is its thickness, along it its length: a ragged or broken wall has many short runs.
    """
    occupied = levels == OCCUPIED_GREY
    lengths = [_runs(occupied), _runs(occupied.T)]
    return np.concatenate(lengths)


def _runs(mask: np.ndarray) -> np.ndarray:
    """Lengths of the runs of True along the rows of ``mask``."""
    padded = np.zeros((mask.shape[0], mask.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    edges = np.diff(padded, axis=1)
    starts, stops = np.nonzero(edges == 1)[1], np.nonzero(edges == -1)[1]
    return stops - starts


def unknown_specks(levels: np.ndarray, metres_per_pixel: float) -> int:
    """The connected unknown regions of a snapped image that known pixels enclose (not touching the image
    border) and that are at most ``SPECK_MAX_M2``: the unseen insides of furniture, the holes between
    diverging beams and the cells a SLAM map left undecided."""
    unknown = (levels == UNKNOWN_GREY).astype(np.uint8)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(unknown, connectivity=8)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    max_pixels = SPECK_MAX_M2 / metres_per_pixel**2
    small = stats[:, cv2.CC_STAT_AREA] <= max_pixels
    small[border] = False
    small[0] = False
    return int(np.count_nonzero(small[:count]))


def image_stats(grey: np.ndarray, metres_per_pixel: float) -> dict[str, Any]:
    """The realism statistics of one map image (grey, any size) whose pixels are ``metres_per_pixel`` wide.

    ``raw_*`` are measured on the image as stored (levels snapped where a state is needed), ``framed_*``
    on the model input it gives (``frame_map_image`` at ``FRAMED_SIZE``). Histograms have
    ``HISTOGRAM_BINS`` equal bins over 0–255 and sum to 1.
    """
    grey = np.asarray(grey, dtype=np.uint8)
    levels = snap_levels(grey)
    framed, transform = frame_map_image(grey, FRAMED_SIZE)
    framed_mpp = metres_per_pixel / transform.scale
    framed_free_m2 = np.count_nonzero(framed == FREE_GREY) * framed_mpp**2
    known = levels != UNKNOWN_GREY
    free_m2 = np.count_nonzero(levels == FREE_GREY) * metres_per_pixel**2
    raw_runs = wall_runs(levels)
    framed_runs = wall_runs(framed)
    exact = np.isin(grey, (OCCUPIED_GREY, UNKNOWN_GREY, FREE_GREY))
    return {
        "raw_histogram": _histogram(grey),
        "framed_histogram": _histogram(framed),
        "raw_grey_levels": int(np.unique(grey).size),
        "raw_intermediate_share": float(1.0 - exact.mean()),
        "raw_occupied_share_of_known": float(np.count_nonzero(levels == OCCUPIED_GREY) / max(1, np.count_nonzero(known))),
        "framed_occupied": float(np.mean(framed == OCCUPIED_GREY)),
        "framed_free": float(np.mean(framed == FREE_GREY)),
        "framed_unknown": float(np.mean(framed == UNKNOWN_GREY)),
        "framed_wall_run_median_px": float(np.median(framed_runs)) if framed_runs.size else math.nan,
        "framed_wall_run_single_share": float(np.mean(framed_runs == 1)) if framed_runs.size else math.nan,
        "raw_wall_run_median_m": float(np.median(raw_runs)) * metres_per_pixel if raw_runs.size else math.nan,
        "raw_wall_run_mean_m": float(np.mean(raw_runs)) * metres_per_pixel if raw_runs.size else math.nan,
        "specks_per_m2_free": unknown_specks(levels, metres_per_pixel) / free_m2 if free_m2 > 0 else math.nan,
        "framed_specks_per_m2_free": unknown_specks(framed, framed_mpp) / framed_free_m2 if framed_free_m2 > 0 else math.nan,
    }


def _histogram(grey: np.ndarray) -> list[float]:
    counts, _ = np.histogram(grey, bins=HISTOGRAM_BINS, range=(0, 256))
    return (counts / max(1, counts.sum())).round(5).tolist()


def set_stats(images: list[tuple[Path, float]]) -> dict[str, Any]:
    """The mean of ``image_stats`` over ``images`` ((path, metres per pixel) pairs), histograms included."""
    if not images:
        raise ValueError("realism statistics need at least one image")
    per_image = [image_stats(read_map_image(path), mpp) for path, mpp in images]
    out: dict[str, Any] = {"images": len(per_image)}
    for key in per_image[0]:
        values = np.array([s[key] for s in per_image], dtype=np.float64)
        out[key] = np.nanmean(values, axis=0).round(6).tolist()
    return out


def real_images(root: Path) -> list[tuple[Path, float]]:
    """Every real snapshot under ``root`` (``*/*.png`` and ``*.png``), at ``REAL_METRES_PER_PIXEL``."""
    paths = sorted(set(root.glob("*.png")) | set(root.glob("*/*.png")))
    if not paths:
        raise FileNotFoundError(f"no real snapshots (*.png) under {root}")
    return [(path, REAL_METRES_PER_PIXEL) for path in paths]


def generated_images(dataset: Path) -> list[tuple[Path, float]]:
    """The snapshots of a generated data set's manifest with their metres per pixel.

    Only the ``published`` image format has a scale that the image itself fixes (the whole grid in the
    square); ``render`` crops to the known cells, so its scale changes with every snapshot.
    """
    config = json.loads((dataset / "generate_config.json").read_text())
    if config.get("image_format") != "published":
        raise ValueError(f"data set {dataset} has image_format={config.get('image_format')!r}; realism statistics "
                         "need image_format=published, whose metres per pixel are known")
    size = int(config["image_size"])
    scales: dict[str, float] = {}
    images = []
    with (dataset / "manifest.csv").open() as handle:
        for row in csv.DictReader(handle):
            building = row["building"]
            if building not in scales:
                scales[building] = published_metres_per_pixel(dataset / "maps" / building / f"{building}.yaml", size)
            images.append((dataset / row["path"], scales[building]))
    return images


def published_metres_per_pixel(map_yaml: Path, size: int) -> float:
    """The pixel width (m) of a ``published_format`` image of the map at ``map_yaml``: its longer side plus
    ``PUBLISHED_MARGIN_FRACTION`` of it on each side, in ``size`` pixels."""
    grid = load_map_server(map_yaml).grid
    side = max(grid.shape)
    return (side + 2 * int(round(PUBLISHED_MARGIN_FRACTION * side))) * grid.resolution_m / size


def write_table(stats: dict[str, dict[str, Any]], out: Path) -> tuple[Path, Path]:
    """``realism.json`` (every statistic, histograms included) and ``realism.md`` (the ``TABLE`` rows) under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    json_path, md_path = out / "realism.json", out / "realism.md"
    json_path.write_text(json.dumps(stats, indent=2))
    names = list(stats)
    lines = ["| statistic | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for key, heading, fmt in TABLE:
        lines.append(f"| {heading} | " + " | ".join(fmt.format(stats[name][key]) for name in names) + " |")
    md_path.write_text("\n".join(lines) + "\n")
    return json_path, md_path


def comparison_figure(sets: dict[str, list[tuple[Path, float]]], stats: dict[str, dict[str, Any]], out: Path,
                      rows: int = 3) -> Path:
    """Side by side, one column per set: ``rows`` snapshots as the model sees them (evenly spread over the
    later two thirds of each set), then the raw grey-level histograms, the framed inputs' level shares and
    each generated set's wall and speck statistics as a ratio to the real snapshots' (1 = as real).

    ``sets`` and ``stats`` have the same names, the real snapshots first."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(sets)
    fig = plt.figure(figsize=(max(9.6, 3.2 * len(names)), 3.1 * (rows + 1)), layout="constrained")
    top, bottom_figure = fig.subfigures(2, 1, height_ratios=[rows, 1.15])
    axes = top.subplots(rows, len(names), squeeze=False)
    for column, name in enumerate(names):
        images = sets[name]
        for row, index in enumerate(np.linspace(len(images) // 3, len(images) - 1, rows).astype(int)):
            ax = axes[row, column]
            ax.imshow(load_map_image(images[index][0], FRAMED_SIZE), cmap="gray", vmin=0, vmax=255)
            ax.set_title(f"{name}\n" + f"{images[index][0].parent.name}/{images[index][0].stem}"[-44:], fontsize=7)
            ax.axis("off")
    bottom = bottom_figure.subplots(1, 3)
    width = 0.8 / len(names)
    offsets = [(k - (len(names) - 1) / 2) * width for k in range(len(names))]
    for offset, name in zip(offsets, names):
        bottom[0].bar(np.arange(HISTOGRAM_BINS) + offset, stats[name]["raw_histogram"], width, label=name)
        bottom[1].bar(np.arange(3) + offset, [stats[name][key] for key in ("framed_occupied", "framed_free", "framed_unknown")],
                      width, label=name)
    bottom[0].set_yscale("log")
    bottom[0].set_xticks([0, 4, 8, 12, 15], ["0", "64", "128", "192", "240"], fontsize=7)
    bottom[0].set_title("raw grey-level histogram (16 bins)", fontsize=8)
    bottom[0].legend(fontsize=6)
    bottom[1].set_xticks(range(3), ["occupied", "free", "unknown"], fontsize=7)
    bottom[1].set_title(f"framed input ({FRAMED_SIZE} px): share of pixels", fontsize=8)
    keys = {"framed_occupied": "framed\noccupied", "framed_wall_run_median_px": "wall run\nmedian px",
            "framed_wall_run_single_share": "1-px\nruns", "specks_per_m2_free": "raw\nspecks/m²",
            "framed_specks_per_m2_free": "framed\nspecks/m²"}
    real = stats[names[0]]
    generated = names[1:]
    ratio_width = 0.8 / max(1, len(generated))
    for k, name in enumerate(generated):
        ratios = [stats[name][key] / real[key] if real[key] else np.nan for key in keys]
        bottom[2].bar(np.arange(len(keys)) + (k - (len(generated) - 1) / 2) * ratio_width, ratios, ratio_width, label=name,
                      color=f"C{k + 1}")
    bottom[2].axhline(1.0, color="C0", linewidth=1, label=names[0])
    bottom[2].set_xticks(range(len(keys)), list(keys.values()), fontsize=6)
    bottom[2].set_title(f"ratio to {names[0]}", fontsize=8)
    bottom[2].legend(fontsize=6)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def compare(real: Path, generated: dict[str, Path], out: Path) -> dict[str, dict[str, Any]]:
    """The realism table and figure of the real snapshots under ``real`` and each generated data set, under ``out``."""
    sets = {"real": real_images(real), **{name: generated_images(path) for name, path in generated.items()}}
    stats = {name: set_stats(images) for name, images in sets.items()}
    write_table(stats, out)
    comparison_figure(sets, stats, out / "realism_slam.png")
    return stats


def _compare_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="training.realism compare", description="realism statistics and figure")
    parser.add_argument("--real", type=Path, required=True, help="folder of real snapshots (one folder per run)")
    parser.add_argument("--generated", nargs="+", required=True, metavar="NAME=DATASET", help="generated data sets")
    parser.add_argument("--out", type=Path, required=True, help="folder for realism.json, realism.md and realism_slam.png")
    args = parser.parse_args(argv)
    generated = {}
    for item in args.generated:
        name, sep, path = item.partition("=")
        if not sep or not name:
            parser.error(f"--generated {item!r} must be NAME=DATASET")
        generated[name] = Path(path)
    compare(args.real, generated, args.out)
    print((args.out / "realism.md").read_text())
    return 0


def main(argv: list[str] | None = None) -> int:
    import sys

    args = sys.argv[1:] if argv is None else argv
    if args and args[0] == "compare":
        return _compare_main(args[1:])
    parser = argparse.ArgumentParser(prog="training.realism", description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path)
    parser.add_argument("real", type=Path)
    parser.add_argument("out", type=Path)
    parsed = parser.parse_args(args)
    print(realism_figure(parsed.dataset, parsed.real, parsed.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
