"""ms per saliency map at 500×500 on this CPU: pytorch-grad-cam Grad-CAM, Grad-CAM++ and the forward-only
fast path (frozen TorchScript, the default, and eager; Grad-CAM++ through the frozen copy too).

All five run in one process on the same model and the same input (a rendered, partially explored
bundled map), interleaved round by round so that background load hits them alike; the median of
``--repeats`` rounds is reported after ``--warmup`` rounds. The weights are the trained checkpoint
when it exists, else a seeded untrained B1 whose BatchNorm statistics are calibrated on map images
(uncalibrated, its activations underflow towards denormals, which is neither realistic nor fast).

    python -m benchmarks bench_saliency      # the harness: results.json and the README table
    python benchmarks/bench_saliency.py [--repeats 15] [--warmup 2] [--size 500] [--threads N]

The second form writes ``benchmarks/results_saliency.json`` with the numbers and the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

if TYPE_CHECKING:
    from explorekit.engine.grid import OccupancyGrid
    from explorekit.nn.model import Classifier

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "plugins" / "explorekit_maps" / "data" / "kth" / "50052750.png"


def partial_map() -> OccupancyGrid:
    """The bundled KTH map 50052750 seen within 15 m of its middle free cell (0.1 m cells)."""
    from explorekit.engine.grid import CellState, OccupancyGrid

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
    """The trained checkpoint when it exists at this size, else a seeded untrained B1 with calibrated BatchNorm."""
    import torch

    from explorekit.nn.model import (
        DEFAULT_CHECKPOINT,
        CheckpointMetadata,
        Classifier,
        build_model,
        calibrate_batch_norm,
        load_checkpoint,
        weights_sha256,
    )
    from explorekit.nn.render import render_grid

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


def run(repeats: int = 15, warmup: int = 2, size: int = 500, threads: int | None = None) -> dict[str, Any]:
    """Time the three CAM methods on one input, interleaved; medians, spread, speed-ups and the machine."""
    import torch
    import torchvision

    from benchmarks.machine import describe
    from explorekit.nn.cam import fast_gradcam, library_cam
    from explorekit.nn.model import configure_torch_threads
    from explorekit.nn.render import render_grid
    from explorekit.nn.saliency import make_saliency_map

    threads = configure_torch_threads(threads)
    net, weights = classifier(size)
    known = partial_map()
    rendered = render_grid(known, size)
    x = net.preprocess(rendered.image)
    methods = {
        "pytorch_grad_cam_gradcam": lambda: library_cam(net, x, "gradcam"),
        "pytorch_grad_cam_gradcam_pp": lambda: library_cam(net, x, "gradcam_pp"),
        "fast_path_gradcam": lambda: fast_gradcam(net, x),
        "fast_path_gradcam_eager": lambda: fast_gradcam(net, x, frozen=False),
        "fast_path_gradcam_pp": lambda: fast_gradcam(net, x, method="gradcam_pp"),
    }
    start = time.perf_counter()
    fast_gradcam(net, x)
    build_s = time.perf_counter() - start
    times: dict[str, list[float]] = {name: [] for name in methods}
    for round_ in range(warmup + repeats):
        for name, method in methods.items():
            start = time.perf_counter()
            method()
            if round_ >= warmup:
                times[name].append((time.perf_counter() - start) * 1000)

    heat = fast_gradcam(net, x).heat
    start = time.perf_counter()
    for _ in range(20):
        render_grid(known, size)
        make_saliency_map(heat, rendered.transform, 0.1)
    post_ms = (time.perf_counter() - start) * 1000 / 20

    library = library_cam(net, x, "gradcam").heat
    diff = float(np.abs(heat - library).max())
    eager_diff = float(np.abs(fast_gradcam(net, x, frozen=False).heat - library).max())
    plusplus_diff = float(np.abs(fast_gradcam(net, x, method="gradcam_pp").heat - library_cam(net, x, "gradcam_pp").heat).max())
    median = {name: statistics.median(values) for name, values in times.items()}
    return {
        "image_size": size,
        "repeats": repeats,
        "warmup": warmup,
        "weights": weights,
        "ms_median": median,
        "ms_min": {name: min(values) for name, values in times.items()},
        "ms_quartiles": {name: [float(q) for q in np.percentile(values, [25, 75])] for name, values in times.items()},
        "speedup_fast_vs_gradcam": median["pytorch_grad_cam_gradcam"] / median["fast_path_gradcam"],
        "speedup_fast_vs_gradcam_pp": median["pytorch_grad_cam_gradcam_pp"] / median["fast_path_gradcam"],
        "speedup_frozen_vs_eager_fast_path": median["fast_path_gradcam_eager"] / median["fast_path_gradcam"],
        "max_abs_diff_fast_vs_gradcam": diff,
        "max_abs_diff_eager_fast_vs_gradcam": eager_diff,
        "max_abs_diff_fast_vs_gradcam_pp": plusplus_diff,
        "frozen_build_and_first_call_s": build_s,
        "render_and_areas_ms": post_ms,
        "machine": {
            **describe(),
            "torch": str(torch.__version__),
            "torchvision": str(torchvision.__version__),
            "torch_threads": threads,
            "load_average_at_end": list(os.getloadavg()),
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--size", type=int, default=500)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--output", type=Path, default=ROOT / "benchmarks" / "results_saliency.json")
    args = parser.parse_args()
    result = run(args.repeats, args.warmup, args.size, args.threads)
    machine, median = result["machine"], result["ms_median"]
    print(f"saliency map {args.size}×{args.size}, {result['weights']}, {machine['torch_threads']} torch threads, {machine['cpu']}")
    print(f"{'method':32s} {'median ms':>10s} {'min ms':>8s}")
    for name in median:
        print(f"{name:32s} {median[name]:10.1f} {result['ms_min'][name]:8.1f}")
    print(f"fast path speed-up vs Grad-CAM: {result['speedup_fast_vs_gradcam']:.2f}×, "
          f"vs Grad-CAM++: {result['speedup_fast_vs_gradcam_pp']:.2f}×")
    print(f"frozen TorchScript copy: built in {result['frozen_build_and_first_call_s']:.1f} s, "
          f"{result['speedup_frozen_vs_eager_fast_path']:.2f}× the eager fast path")
    print(f"max |fast − pytorch-grad-cam| = {result['max_abs_diff_fast_vs_gradcam']:.2e} "
          f"(eager: {result['max_abs_diff_eager_fast_vs_gradcam']:.2e}; Grad-CAM++: {result['max_abs_diff_fast_vs_gradcam_pp']:.2e}); "
          f"render + areas: {result['render_and_areas_ms']:.1f} ms")
    args.output.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    sys.path[:0] = [str(ROOT), str(ROOT / "plugins")]
    main()
