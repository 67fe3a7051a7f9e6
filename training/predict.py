"""P(explored) of unlabelled map images, their Grad-CAM heat, and its agreement with the published heat.

``explorekit predict-termination PATH... [--checkpoint C] [--out O] [--saliency]`` scores every map image
it is given: a file, or a folder's images (not its subfolders, except ``EXPLORED/`` and ``NOT_EXPLORED/``,
so a published-layout folder is scored whole). Images are framed as the checkpoint's inputs
(``Classifier.frame``). It writes to ``O`` (default: a new ``outputs/predict-termination/<time>``):

- ``probabilities.csv``: ``path,p_explored``, one row per image, the path as found from the given one;
- ``plots/<run>.png``: P(explored) against the snapshot number, one plot per run of two or more snapshots
  (``snapshot_runs`` says how names make runs);
- with ``--saliency``, ``saliency/<input folder>/<path inside it>`` (as PNG): the ``not-explored`` Grad-CAM
  heat, 0–255, in the frame and size of the image file (``heat_in_source``); ``<input folder>`` is the
  given folder's name (a given file's parent's), so images of several inputs cannot overwrite each other.

``explorekit saliency-agreement MANIFEST [--split val]`` compares that heat with the published
classifier's on the maps of a data-set manifest (``saliency_agreement``).
"""

from __future__ import annotations

import argparse
import csv
import itertools
import re
import sys
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from explorekit.engine.transform import ImageTransform
from explorekit.nn.render import MapImageError, read_map_image

if TYPE_CHECKING:
    from explorekit.nn.cam import CamResult
    from explorekit.nn.model import Classifier

IMAGE_SUFFIXES = frozenset({".png", ".pgm", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"})
LABEL_FOLDERS = ("EXPLORED", "NOT_EXPLORED")
OUTPUTS = Path("outputs")
NUMBER = re.compile(r"\d+(?:\.\d+)?")
PUBLISHED_SALIENCY_SIZE = 125
MAX_LISTED_PROBLEMS = 20


class TerminationInputError(ValueError):
    """A path, image or manifest that the termination commands cannot use; the message names it and why."""


@dataclass(frozen=True)
class MapFile:
    """One map image found from the given paths.

    ``path`` is the file as found from the given path; ``group`` the label of the folder it was
    found in (the given folder, or a given file's parent), unique per call; ``name`` its path inside
    that folder. Runs are made within a group; saliency is written to ``saliency/<group>/<name>``.
    """

    path: Path
    group: str
    name: str


@dataclass(frozen=True)
class FramedImages:
    """Model inputs of some image files (``[N, size, size]`` uint8), their source → input transforms and source shapes."""

    images: np.ndarray
    transforms: list[ImageTransform]
    shapes: list[tuple[int, int]]


@dataclass(frozen=True)
class Run:
    """Snapshots of one run: their snapshot numbers (ascending) and their indices in the file list."""

    label: str
    numbers: list[float]
    indices: list[int]


@dataclass(frozen=True)
class PredictionReport:
    """What ``predict_termination`` computed and wrote."""

    files: list[MapFile]
    p_explored: np.ndarray
    runs: list[Run]
    probabilities_csv: Path
    plots: list[Path]
    saliency: list[Path]


@dataclass(frozen=True)
class AgreementReport:
    """Pearson correlation of our heat with the published heat, per map, and where it was written."""

    names: list[str]
    pearson: np.ndarray
    median_pearson: float
    table_csv: Path
    overlay_png: Path


def new_output_dir(command: str) -> Path:
    """A new, empty ``outputs/<command>/<YYYY-MM-DD_HH-MM-SS>`` under the working directory.

    A second call within the same second gets ``…-2``, ``…-3``, so no call writes over an earlier
    one's results.
    """
    parent = OUTPUTS / command
    parent.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y-%m-%d_%H-%M-%S")
    folder, attempt = parent / stamp, 1
    while True:
        try:
            folder.mkdir()
            return folder
        except FileExistsError:
            attempt += 1
            folder = parent / f"{stamp}-{attempt}"


def find_map_files(paths: Sequence[str | Path]) -> list[MapFile]:
    """Every map image named by ``paths`` (files, or folders: their images and those in ``EXPLORED/``, ``NOT_EXPLORED/``).

    Each file once, in the order given and, within a folder, by name. Raises
    ``TerminationInputError`` for a path that does not exist or a folder that holds no image.
    """
    if not paths:
        raise TerminationInputError("no path given; pass map image files or folders of them")
    found: dict[Path, MapFile] = {}
    labels: dict[Path, str] = {}
    for given in map(Path, paths):
        if given.is_dir():
            files = _folder_images(given)
            if not files:
                raise TerminationInputError(
                    f"{given} holds no map image ({', '.join(sorted(IMAGE_SUFFIXES))}) directly or in "
                    f"{'/ or '.join(LABEL_FOLDERS)}/")
            group = _group_label(given, labels)
            for file in files:
                found.setdefault(file.resolve(), MapFile(file, group, file.relative_to(given).as_posix()))
        elif given.is_file():
            found.setdefault(given.resolve(), MapFile(given, _group_label(given.parent, labels), given.name))
        else:
            raise TerminationInputError(f"{given} does not exist (expected a map image file or a folder of them)")
    return list(found.values())


def _folder_images(folder: Path) -> list[Path]:
    folders = [folder, *(folder / name for name in LABEL_FOLDERS if (folder / name).is_dir())]
    return [p for sub in folders for p in sorted(sub.iterdir()) if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES]


def _group_label(folder: Path, labels: dict[Path, str]) -> str:
    """The folder's name, made unique among the folders of this call (``intel``, ``intel-2``)."""
    key = folder.resolve()
    if key not in labels:
        base = key.name or "root"
        taken = set(labels.values())
        candidates = itertools.chain([base], (f"{base}-{i}" for i in itertools.count(2)))
        labels[key] = next(label for label in candidates if label not in taken)
    return labels[key]


def frame_files(classifier: Classifier, paths: Sequence[Path]) -> FramedImages:
    """Read every image file and frame it as ``classifier``'s input (``Classifier.frame``).

    Reads them all before any is scored; raises ``TerminationInputError`` listing every file that
    cannot be used as a map image.
    """
    size = classifier.input_size
    images = np.zeros((len(paths), size, size), dtype=np.uint8)
    transforms, shapes, bad = [], [], []
    for i, path in enumerate(paths):
        try:
            grey = read_map_image(path)
        except MapImageError as error:
            bad.append(str(error))
            continue
        framed = classifier.frame(grey)
        images[i] = framed.image
        transforms.append(framed.transform)
        shapes.append(grey.shape)
    if bad:
        raise TerminationInputError(f"{len(bad)} of {len(paths)} images cannot be used:\n  "
                                    + "\n  ".join(bad[:MAX_LISTED_PROBLEMS]))
    return FramedImages(images, transforms, shapes)


def p_explored(classifier: Classifier, images: np.ndarray, batch_size: int = 16) -> np.ndarray:
    """P(explored) of every model input, forward only, in batches on the CPU."""
    import torch

    from explorekit.nn.model import configure_torch_threads
    from training.train import predict

    configure_torch_threads()
    return predict(classifier, images, batch_size, torch.device("cpu"))


def not_explored_cam(classifier: Classifier, image: np.ndarray) -> CamResult:
    """The ``not-explored`` Grad-CAM of one model input (in [0, 1], input size) and P(explored) of the same pass.

    The forward-only CAM where it equals Grad-CAM (``explorekit.nn.cam.fast_path_problem``), else the
    library's; eager, as a one-off command gains nothing from building the TorchScript copy.
    """
    from explorekit.nn.cam import fast_gradcam, fast_path_problem, library_cam

    x = classifier.preprocess(image)
    if fast_path_problem(classifier.module, classifier.module.features[-1]) is None:
        return fast_gradcam(classifier, x, frozen=False)
    return library_cam(classifier, x)


def heat_in_source(heat: np.ndarray, transform: ImageTransform, shape: tuple[int, int]) -> np.ndarray:
    """A model-input heat map drawn in the frame of the image it came from (``shape``, float32).

    Every source pixel takes the value of the model pixel that shows it (the one holding its centre,
    ``ImageTransform.cell_to_pixel``); pixels outside the framed square were not seen: 0.
    """
    rows, cols = transform.cells_to_pixels(np.arange(shape[0]), np.arange(shape[1]))
    row_in = (rows >= 0) & (rows < heat.shape[0])
    col_in = (cols >= 0) & (cols < heat.shape[1])
    out = np.zeros(shape, dtype=np.float32)
    out[np.ix_(row_in, col_in)] = heat[np.ix_(rows[row_in], cols[col_in])]
    return out


def heat_to_grey(heat: np.ndarray) -> np.ndarray:
    """Heat in [0, 1] → grey uint8 0–255, the published saliency files' scale."""
    return np.round(np.clip(heat, 0.0, 1.0) * 255).astype(np.uint8)


def snapshot_runs(files: Sequence[MapFile]) -> list[Run]:
    """The runs among ``files``: files of one group whose names are equal once their snapshot number is removed.

    Names are compared by their shape (every number replaced by ``#``). Within a group, the snapshot
    number of a shape is the number position whose removal leaves the largest runs on average (ties:
    the last position): ``map12fr79`` … ``map20fr79`` is the run ``map*fr79`` (12 … 20), not one run ``map12fr*``
    per file; ``4-0@run2@55.0Map`` belongs to ``4-0@run2@*Map``; ``snapshot_07`` to ``snapshot_*``.
    A lone file of a shape takes its last number. Names without a number belong to no run.
    """
    shapes: dict[tuple[str, str], list[int]] = defaultdict(list)
    for i, file in enumerate(files):
        stem = Path(file.name).stem
        if NUMBER.search(stem):
            shapes[(file.group, NUMBER.sub("#", stem))].append(i)
    members: dict[str, list[tuple[float, int]]] = defaultdict(list)
    for (group, _), indices in shapes.items():
        stems = [Path(files[i].name).stem for i in indices]
        position = _snapshot_position([[m.group() for m in NUMBER.finditer(s)] for s in stems])
        for i, stem in zip(indices, stems):
            match = list(NUMBER.finditer(stem))[position]
            key = f"{group}/{stem[:match.start()]}*{stem[match.end():]}"
            members[key].append((float(match.group()), i))
    return [Run(label, [n for n, _ in sorted(pairs)], [i for _, i in sorted(pairs)]) for label, pairs in sorted(members.items())]


def _snapshot_position(numbers: list[list[str]]) -> int:
    """Which number of names of one shape counts the snapshots: the one whose removal leaves the fewest, largest runs."""
    def runs_without(position: int) -> int:
        return len({tuple(n[:position] + n[position + 1:]) for n in numbers})

    return max(range(len(numbers[0])), key=lambda position: (-runs_without(position), position))


def plot_run(numbers: Sequence[float], p: Sequence[float], path: Path, title: str) -> Path:
    """P(explored) against the snapshot number, with the 0.5 threshold, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 2.8))
    ax.plot(numbers, p, marker="o")
    ax.axhline(0.5, color="grey", linestyle="--", linewidth=1)
    ax.set_xlabel("snapshot number")
    ax.set_ylabel("P(explored)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _plot_name(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9@.+-]+", "_", label.replace("*", "N")) + ".png"


def predict_termination(
    paths: Sequence[str | Path],
    checkpoint: str | Path | None = None,
    out_dir: str | Path | None = None,
    *,
    saliency: bool = False,
    batch_size: int = 16,
) -> PredictionReport:
    """Score every map image under ``paths`` with ``checkpoint`` (``None`` → the shipped one) and write the results.

    See the module docstring for what goes to ``out_dir`` (default ``new_output_dir``). Raises
    ``TerminationInputError`` for a missing path, an empty folder or unusable images (before anything
    is written) and ``explorekit.nn.model.CheckpointError`` for a missing or incompatible checkpoint.
    """
    from explorekit.nn.model import load_checkpoint

    files = find_map_files(paths)
    classifier = load_checkpoint(checkpoint)
    framed = frame_files(classifier, [f.path for f in files])
    out = Path(out_dir) if out_dir is not None else new_output_dir("predict-termination")
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    if saliency:
        p = np.zeros(len(files))
        for i, file in enumerate(files):
            cam = not_explored_cam(classifier, framed.images[i])
            p[i] = cam.p_explored
            target = (out / "saliency" / file.group / file.name).with_suffix(".png")
            target.parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(target), heat_to_grey(heat_in_source(cam.heat, framed.transforms[i], framed.shapes[i])))
            written.append(target)
    else:
        p = p_explored(classifier, framed.images, batch_size)
    csv_path = out / "probabilities.csv"
    with csv_path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["path", "p_explored"])
        writer.writerows((file.path.as_posix(), f"{prob:.6f}") for file, prob in zip(files, p))
    runs = [run for run in snapshot_runs(files) if len(run.indices) >= 2]
    plots = [plot_run(run.numbers, p[run.indices], out / "plots" / _plot_name(run.label), run.label) for run in runs]
    return PredictionReport(files, p, runs, csv_path, plots, written)


def format_prediction(report: PredictionReport) -> str:
    """The printed summary: per run the first and last P(explored), then the output files."""
    lines = [f"{len(report.files)} images scored"]
    for run in report.runs:
        p = report.p_explored[run.indices]
        lines.append(f"  {run.label}: {len(p)} snapshots, P(explored) {p[0]:.4f} (first) -> {p[-1]:.4f} (last), max {p.max():.4f}")
    lines.append(f"probabilities: {report.probabilities_csv}")
    if report.plots:
        lines.append(f"plots: {report.plots[0].parent}")
    if report.saliency:
        lines.append(f"saliency: {report.probabilities_csv.parent / 'saliency'}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``explorekit predict-termination PATH... [--checkpoint C] [--out O] [--saliency]``; exit 2 on bad input."""
    parser = argparse.ArgumentParser(prog="predict-termination", description="P(explored) of unlabelled map images, "
                                     "a plot per run of snapshots and, with --saliency, each image's Grad-CAM heat")
    parser.add_argument("paths", nargs="+", type=Path, help="map image files or folders of them")
    parser.add_argument("--checkpoint", type=Path, default=None, help="termination checkpoint (default: the shipped one)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: a new outputs/predict-termination/<time>)")
    parser.add_argument("--saliency", action="store_true", help="also write each image's not-explored Grad-CAM heat")
    args = parser.parse_args(argv)
    from explorekit.nn.model import CheckpointError

    try:
        report = predict_termination(args.paths, args.checkpoint, args.out, saliency=args.saliency)
    except (TerminationInputError, CheckpointError) as error:
        print(f"predict-termination: {error}", file=sys.stderr)
        return 2
    print(format_prediction(report))
    return 0


def manifest_maps(manifest: str | Path, split: str = "val") -> list[tuple[Path, Path]]:
    """(map image, published saliency) of every row of a data-set manifest with ``split``.

    The manifest's ``path`` is relative to its folder (``images/<EXPLORED|NOT_EXPLORED>/<file>``, with
    ``images`` the published collection); the published heat is ``<collection>/saliency/<file>``.
    Raises ``TerminationInputError`` when the manifest, a row's image or its saliency file is missing.
    """
    manifest = Path(manifest)
    if not manifest.is_file():
        raise TerminationInputError(f"manifest {manifest} does not exist")
    with manifest.open(newline="") as handle:
        rows = [row for row in csv.DictReader(handle) if row.get("split") == split]
    if not rows:
        raise TerminationInputError(f"manifest {manifest} has no row with split={split!r} (and a 'path' column)")
    pairs = [(manifest.parent / row["path"], (manifest.parent / row["path"]).parent.parent / "saliency" / Path(row["path"]).name)
             for row in rows]
    missing = [str(p) for pair in pairs for p in pair if not p.is_file()]
    if missing:
        raise TerminationInputError(f"{len(missing)} files of manifest {manifest} are missing:\n  "
                                    + "\n  ".join(missing[:MAX_LISTED_PROBLEMS]))
    return pairs


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of two equal-shaped arrays; NaN when either is constant."""
    a, b = a.astype(np.float64).ravel(), b.astype(np.float64).ravel()
    a, b = a - a.mean(), b - b.mean()
    norm = float(np.sqrt(np.dot(a, a) * np.dot(b, b)))
    return float(np.dot(a, b) / norm) if norm > 0 else float("nan")


def saliency_agreement(
    manifest: str | Path,
    checkpoint: str | Path | None = None,
    out_dir: str | Path | None = None,
    *,
    split: str = "val",
    overlays: int = 4,
) -> AgreementReport:
    """Median Pearson correlation of our ``not-explored`` heat with the published classifier's on a manifest's ``split`` maps.

    Our heat is drawn in the map image's frame (``heat_in_source``, 500 × 500 for the published maps)
    and area-averaged to the published heat's 125 × 125. Writes ``agreement.csv`` (``path,pearson``)
    and ``overlays.png`` (ours beside theirs on ``overlays`` maps spread over the list) to ``out_dir``
    (default: a new ``outputs/saliency-agreement/<time>``). Maps where either heat is constant have
    no correlation (NaN) and are left out of the median.
    """
    from explorekit.nn.model import load_checkpoint

    pairs = manifest_maps(manifest, split)
    classifier = load_checkpoint(checkpoint)
    framed = frame_files(classifier, [image for image, _ in pairs])
    side = PUBLISHED_SALIENCY_SIZE
    ours, theirs, r = [], [], np.zeros(len(pairs))
    for i, (_, published) in enumerate(pairs):
        heat = heat_in_source(not_explored_cam(classifier, framed.images[i]).heat, framed.transforms[i], framed.shapes[i])
        ours.append(cv2.resize(heat, (side, side), interpolation=cv2.INTER_AREA))
        theirs.append(cv2.resize(read_map_image(published), (side, side), interpolation=cv2.INTER_AREA) / 255.0)
        r[i] = pearson(ours[-1], theirs[-1])
    out = Path(out_dir) if out_dir is not None else new_output_dir("saliency-agreement")
    out.mkdir(parents=True, exist_ok=True)
    names = [image.name for image, _ in pairs]
    table = out / "agreement.csv"
    with table.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["path", "pearson"])
        writer.writerows((image.as_posix(), f"{value:.4f}") for (image, _), value in zip(pairs, r))
    shown = np.unique(np.linspace(0, len(pairs) - 1, min(overlays, len(pairs))).round().astype(int))
    figure = _plot_overlays([(read_map_image(pairs[i][0]), ours[i], theirs[i], names[i], r[i]) for i in shown], out / "overlays.png")
    finite = r[np.isfinite(r)]
    return AgreementReport(names, r, float(np.median(finite)) if finite.size else float("nan"), table, figure)


def _plot_overlays(rows: list[tuple[np.ndarray, np.ndarray, np.ndarray, str, float]], path: Path) -> Path:
    """One row per map: the map with our heat, the map with the published heat (jet, half transparent)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows), 2, figsize=(6, 3 * len(rows)), squeeze=False)
    for (grey, ours, theirs, name, r), pair in zip(rows, axes):
        for ax, heat, title in zip(pair, (ours, theirs), (f"ours (r = {r:.2f})", "published")):
            ax.imshow(grey, cmap="gray", vmin=0, vmax=255)
            ax.imshow(cv2.resize(heat.astype(np.float32), grey.shape[::-1]), cmap="jet", vmin=0, vmax=1, alpha=0.5)
            ax.set_title(f"{title}\n{name}", fontsize=7)
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def agreement_main(argv: list[str] | None = None) -> int:
    """``explorekit saliency-agreement MANIFEST [--split S] [--checkpoint C] [--out O] [--overlays K]``; exit 2 on bad input."""
    parser = argparse.ArgumentParser(prog="saliency-agreement", description=saliency_agreement.__doc__.splitlines()[0])
    parser.add_argument("manifest", type=Path, help="data-set manifest.csv (path, split, …), e.g. datasets/published/manifest.csv")
    parser.add_argument("--split", default="val", help="the manifest rows to compare (default: val)")
    parser.add_argument("--checkpoint", type=Path, default=None, help="termination checkpoint (default: the shipped one)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: a new outputs/saliency-agreement/<time>)")
    parser.add_argument("--overlays", type=int, default=4, help="maps shown in overlays.png (default: 4)")
    args = parser.parse_args(argv)
    from explorekit.nn.model import CheckpointError

    try:
        report = saliency_agreement(args.manifest, args.checkpoint, args.out, split=args.split, overlays=args.overlays)
    except (TerminationInputError, MapImageError, CheckpointError) as error:
        print(f"saliency-agreement: {error}", file=sys.stderr)
        return 2
    finite = int(np.isfinite(report.pearson).sum())
    print(f"median Pearson {report.median_pearson:.4f} over {finite} of {len(report.names)} maps "
          f"(split {args.split})\ntable: {report.table_csv}\noverlays: {report.overlay_png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
