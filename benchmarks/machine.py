"""The machine a benchmark ran on (stored with every result), and the thread setting the engine suites run under."""

from __future__ import annotations

import os
import platform
from collections.abc import Callable
from pathlib import Path
from typing import Any


def describe() -> dict[str, str | int]:
    """CPU model, core count, memory and interpreter: enough to tell two result files apart."""
    cpu = "unknown"
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    memory_gib = 0.0
    meminfo = Path("/proc/meminfo")
    if meminfo.exists():
        total_kib = int(meminfo.read_text().split()[1])
        memory_gib = round(total_kib / 2**20, 1)
    import numpy

    return {
        "cpu": cpu,
        "cores": os.cpu_count() or 0,
        "memory_gib": memory_gib,
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "platform": platform.platform(),
    }


def on_one_opencv_thread(measure: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """Run ``measure`` with OpenCV held to one thread (numba kernels are serial), then restore the setting."""
    import cv2

    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        return measure()
    finally:
        cv2.setNumThreads(threads)
