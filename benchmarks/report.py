"""Render ``benchmarks/results.json`` as the Markdown table in README.md (between the bench markers)."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- bench:start -->", "<!-- bench:end -->"


def rows(report: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(measure, value, target) rows for every suite present in the report."""
    out: list[tuple[str, str, str]] = []
    engine = report.get("bench_engine")
    if engine:
        out += [
            ("NF episode on kth_50052750, simulated s per wall s (median of 3 seeds, 1 core)",
             f"{engine['nf_real_time_factor_median']:.0f}×", "≥ 200×"),
            ("one 360-beam 10 m ray cast", f"{engine['raycast_360_ms']:.3f} ms", ""),
            ("one scan: ray cast + noise + occupancy update", f"{engine['scan_and_update_ms']:.3f} ms", ""),
            ("one frontier detection (half-explored kth_50052750)", f"{engine['frontier_detection_ms']:.2f} ms", ""),
            ("one inflation of the known grid", f"{engine['inflation_ms']:.2f} ms", ""),
            ("one distance field (Dijkstra, half-explored kth_50052750)", f"{engine['distance_field_ms']:.2f} ms", ""),
        ]
    saliency = report.get("bench_saliency")
    if saliency:
        ms = saliency["ms_median"]
        out += [
            ("saliency map 500×500, pytorch-grad-cam Grad-CAM", f"{ms['pytorch_grad_cam_gradcam']:.0f} ms", ""),
            ("saliency map 500×500, pytorch-grad-cam Grad-CAM++", f"{ms['pytorch_grad_cam_gradcam_pp']:.0f} ms", ""),
            ("saliency map 500×500, forward-only fast path", f"{ms['fast_path_gradcam']:.0f} ms",
             f"≥ 3× faster ({saliency['speedup_fast_vs_gradcam']:.1f}× measured)"),
        ]
    return out


def table(report: dict[str, Any]) -> str:
    machine = report.get("machine", {})
    lines = [
        f"Measured on {machine.get('cpu', '?')}, {machine.get('cores', '?')} cores, {machine.get('memory_gib', '?')} GiB, "
        f"Python {machine.get('python', '?')} (`benchmarks/results.json`).",
        "",
        "| measure | median | target |",
        "|---|---|---|",
    ]
    lines += [f"| {m} | {v} | {t} |" for m, v, t in rows(report)]
    return "\n".join(lines)


def update_readme() -> None:
    report = json.loads((ROOT / "benchmarks" / "results.json").read_text())
    readme = ROOT / "README.md"
    text = readme.read_text()
    block = f"{START}\n{table(report)}\n{END}"
    text = re.sub(re.escape(START) + ".*?" + re.escape(END), lambda _: block, text, flags=re.S)
    readme.write_text(text)


if __name__ == "__main__":
    update_readme()
