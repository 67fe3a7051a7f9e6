"""ms per saliency map at 500×500 on this CPU: pytorch-grad-cam Grad-CAM, Grad-CAM++ and the forward-only fast path.

All three run in one process on the same model and the same input (a rendered, partially explored
bundled map), interleaved round by round so that background load hits them alike; the median of
``--repeats`` rounds is reported after ``--warmup`` rounds. The weights are the trained checkpoint
when it exists, else a seeded untrained B1 whose BatchNorm statistics are calibrated on map images
(uncalibrated, its activations underflow towards denormals, which is neither realistic nor fast).

    python benchmarks/bench_saliency.py [--repeats 15] [--warmup 2] [--size 500] [--threads N]

Writes ``benchmarks/results_saliency.json`` with the numbers and a description of the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import torch
import torchvision

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "plugins")]

from explorekit.cam import fast_gradcam, library_cam  # noqa: E402
from explorekit.grid import CellState, OccupancyGrid  # noqa: E402
from explorekit.model import (  # noqa: E402
    DEFAULT_CHECKPOINT,
    CheckpointMetadata,
    Classifier,
    build_model,
    calibrate_batch_norm,
    configure_torch_threads,
    load_checkpoint,
    weights_sha256,
)
from explorekit.render import render_grid  # noqa: E402
from explorekit.saliency import make_saliency_map  # noqa: E402

MAP = ROOT / "plugins" / "explorekit_maps" / "data" / "kth" / "50052750.png"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def partial_map() -> OccupancyGrid:
    """The bundled KTH map 50052750 seen within 15 m of its middle free cell (0.1 m cells)."""
    image = cv2.imread(str(MAP), cv2.IMREAD_GRAYSCALE)
    data = np.full(image.shape, CellState.UNKNOWN, dtype=np.int8)
    data[image == 254] = CellState.FREE
    data[image == 0] = CellState.OCCUPIED
    free = np.argwhere(data == CellState.FREE)
    centre = free[np.argmin(((free - np.array(data.shape) / 2) ** 2).sum(axis=1))]
    rows, cols = np.indices(data.shape)
    data[(rows - centre[0]) ** 2 + (cols - centre[1]) ** 2 > 150**2] = CellState.UNKNOWN
    return OccupancyGrid(data, 0.1)


def classifier(size: int) -> tuple[Classifier, str]:
    if DEFAULT_CHECKPOINT.is_file():
        loaded = load_checkpoint(DEFAULT_CHECKPOINT)
        if loaded.input_size == size:
            return loaded, f"trained checkpoint {DEFAULT_CHECKPOINT.name}"
    torch.manual_seed(0)
    model = build_model()
    net = Classifier(model, CheckpointMetadata(input_size=size), "")
    grid = partial_map()
    batch = torch.cat([net.preprocess(render_grid(grid, size, margin_m=m).image) for m in (0.0, 10.0, 40.0)])
    calibrate_batch_norm(model, batch)
    net = Classifier(model, net.metadata, weights_sha256(model.state_dict()))
    return net, "untrained B1, BatchNorm statistics calibrated on map images (timing only)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--size", type=int, default=500)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--output", type=Path, default=ROOT / "benchmarks" / "results_saliency.json")
    args = parser.parse_args()

    threads = configure_torch_threads(args.threads)
    net, weights = classifier(args.size)
    known = partial_map()
    rendered = render_grid(known, args.size)
    x = net.preprocess(rendered.image)
    methods = {
        "pytorch_grad_cam_gradcam": lambda: library_cam(net, x, "gradcam"),
        "pytorch_grad_cam_gradcam_pp": lambda: library_cam(net, x, "gradcam_pp"),
        "fast_path_gradcam": lambda: fast_gradcam(net, x),
    }
    times: dict[str, list[float]] = {name: [] for name in methods}
    for round_ in range(args.warmup + args.repeats):
        for name, run in methods.items():
            start = time.perf_counter()
            run()
            elapsed = (time.perf_counter() - start) * 1000
            if round_ >= args.warmup:
                times[name].append(elapsed)

    heat = fast_gradcam(net, x).heat
    start = time.perf_counter()
    for _ in range(20):
        render_grid(known, args.size)
        make_saliency_map(heat, rendered.transform, 0.1)
    post_ms = (time.perf_counter() - start) * 1000 / 20

    diff = float(np.abs(fast_gradcam(net, x).heat - library_cam(net, x, "gradcam").heat).max())
    median = {name: statistics.median(values) for name, values in times.items()}
    ratio = median["pytorch_grad_cam_gradcam"] / median["fast_path_gradcam"]
    result = {
        "image_size": args.size,
        "repeats": args.repeats,
        "warmup": args.warmup,
        "weights": weights,
        "ms_median": median,
        "ms_min": {name: min(values) for name, values in times.items()},
        "ms_quartiles": {name: [float(q) for q in np.percentile(values, [25, 75])] for name, values in times.items()},
        "speedup_fast_vs_gradcam": ratio,
        "speedup_fast_vs_gradcam_pp": median["pytorch_grad_cam_gradcam_pp"] / median["fast_path_gradcam"],
        "max_abs_diff_fast_vs_gradcam": diff,
        "render_and_areas_ms": post_ms,
        "machine": {
            "cpu": cpu_model(),
            "cores": os.cpu_count(),
            "torch_threads": threads,
            "torch": str(torch.__version__),
            "torchvision": str(torchvision.__version__),
            "python": platform.python_version(),
            "load_average_at_end": list(os.getloadavg()),
        },
    }
    print(f"saliency map {args.size}×{args.size}, {weights}, {threads} torch threads, {cpu_model()}")
    print(f"{'method':32s} {'median ms':>10s} {'min ms':>8s}")
    for name in methods:
        print(f"{name:32s} {median[name]:10.1f} {result['ms_min'][name]:8.1f}")
    print(f"fast path speed-up vs Grad-CAM: {ratio:.2f}×, vs Grad-CAM++: {result['speedup_fast_vs_gradcam_pp']:.2f}×")
    print(f"max |fast − pytorch-grad-cam| = {diff:.2e}; render + areas: {post_ms:.1f} ms")
    args.output.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
