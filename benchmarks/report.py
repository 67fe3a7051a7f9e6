"""Render ``benchmarks/results.json`` as the Markdown table in README.md (between the bench markers)."""

from __future__ import annotations

import json
import re
import statistics
from pathlib import Path
from typing import Any

from benchmarks.bench_scaling import fit_exponent

ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- bench:start -->", "<!-- bench:end -->"
PROFILE_START, PROFILE_END = "<!-- profile:start -->", "<!-- profile:end -->"
COMPONENT_NAMES = {
    "distance": "distance field (one Dial's-bucket search per decision)",
    "simulate": "simulate (move, scans, occupancy updates, coverage)",
    "saliency": "saliency (render + forward-only Grad-CAM + areas)",
    "inflate": "incremental frontier and traversable masks",
    "frontiers": "frontier chains (labelled over frontier cells)",
    "snap": "centroid snapping",
    "termination": "termination criteria",
    "strategy": "strategy (utility)",
    "overlays": "saliency overlays (runner.overlay_every)",
}


def rows(report: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(measure, value, target) rows for every suite present in the report."""
    out: list[tuple[str, str, str]] = []
    engine = report.get("bench_engine")
    if engine:
        out += [
            ("NF episode on kth_50052750, simulated s per wall s (median of 3 seeds, 1 core)",
             f"{engine['nf_real_time_factor_median']:.0f}×", "≥ 1000×"),
        ]
        for key in ("nf_s_minus2_gradcam", "nf_s_minus2_gradcam_every_decision"):
            if key not in engine:
                continue
            episode = engine[key]
            pace = episode.get("recompute_fraction", 0.0)
            read = (f"as configured: read when > {pace:g} of the map changed or termination.cnn.every_s passed" if pace
                    else "read at every decision")
            out.append((f"NF+S(−2) episode on kth_50052750, Grad-CAM and the cnn criterion (record), {read} (shipped checkpoint)",
                        f"{episode['speedup']:.0f}×", "≥ 100×"))
            if "learned_share" in episode:
                out.append(("the learned parts' share of that episode's wall time (saliency + termination)",
                            f"{episode['learned_share']:.0%} ({episode['decisions']} decisions, peak RSS {episode['peak_rss_mb']:.0f} MB)",
                            "≤ 50 %, ≤ 1.5 GB" if key == "nf_s_minus2_gradcam" else "(for comparison)"))
        out.append(("one 360-beam 10 m ray cast", f"{engine['raycast_360_ms']:.3f} ms", "≤ 0.3 ms"))
        if "raycast_360_numpy_reference_ms" in engine:
            out.append(("the same cast, per-beam numpy ray march (reference)", f"{engine['raycast_360_numpy_reference_ms']:.2f} ms",
                        f"≥ 5× slower ({engine['raycast_speedup_vs_numpy']:.0f}× measured)"))
        out += [
            ("one scan: ray cast + noise + occupancy update", f"{engine['scan_and_update_ms']:.3f} ms", ""),
            ("full frontier detection (half-explored kth_50052750)", f"{engine['frontier_detection_ms']:.2f} ms", ""),
            ("full inflation of the known grid", f"{engine['inflation_ms']:.2f} ms", ""),
        ]
        if "incremental_masks_and_chains_one_scan_window_ms" in engine:
            out.append(("incremental masks + chains after one scan window (same map)",
                        f"{engine['incremental_masks_and_chains_one_scan_window_ms']:.2f} ms", ""))
        out.append(("one distance field (Dial's buckets, half-explored kth_50052750)", f"{engine['distance_field_ms']:.2f} ms", ""))
        if "distance_field_heap_reference_ms" in engine:
            out.append(("the same, binary-heap Dijkstra (reference)", f"{engine['distance_field_heap_reference_ms']:.2f} ms",
                        f"{engine['distance_field_speedup_vs_heap']:.1f}× slower"))
        if "distance_field_largest_known_ms" in engine:
            out.append((f"one distance field on the whole largest map, fully known ({engine['largest_map']}, "
                        f"{engine['largest_reachable_cells']} reachable cells; the worst case)",
                        f"{engine['distance_field_largest_known_ms']:.1f} ms",
                        f"≤ 100 ms (heap: {engine['distance_field_largest_heap_ms']:.0f} ms)"))
    scaling = report.get("bench_scaling")
    if scaling:
        largest = max(scaling["episodes"], key=lambda m: m["reachable_cells"])
        ms = largest["ms_per_decision"]
        covered = largest.get("covered_cells", 0) / max(1, largest["reachable_cells"])
        where = (f"largest map ({largest['map']}, {largest['shape'][0]}×{largest['shape'][1]}; its episode: "
                 f"{largest['decisions']} decisions, {100 * covered:.0f} % covered)")
        out += [
            (f"frontier chains + incremental mask updates per decision, {where}",
             f"{ms['frontiers'] + ms['inflate']:.2f} ms", "≤ 5 ms"),
            (f"distance field per decision, {where}", f"{ms['distance']:.1f} ms", "≤ 100 ms"),
            ("peak memory of the benchmark process after every episode of bench_scaling", f"{largest['peak_rss_mb']:.0f} MB",
             "≤ 1.5 GB per worker (table1 workers: see docs/results)"),
            ("fitted exponent of cost per decision vs reachable cells (see benchmarks/README.md)",
             ", ".join(f"{k} {v:.2f}" for k, v in scaling["exponents"].items() if v is not None), "≤ 1"),
        ]
    saliency = report.get("bench_saliency")
    if saliency:
        ms = saliency["ms_median"]
        out += [
            ("saliency map 500×500, pytorch-grad-cam Grad-CAM", f"{ms['pytorch_grad_cam_gradcam']:.0f} ms", ""),
            ("saliency map 500×500, pytorch-grad-cam Grad-CAM++", f"{ms['pytorch_grad_cam_gradcam_pp']:.0f} ms", ""),
            ("saliency map 500×500, forward-only fast path, eager network", f"{ms['fast_path_gradcam_eager']:.0f} ms", ""),
            ("saliency map 500×500, forward-only fast path through the frozen TorchScript copy (the default)",
             f"{ms['fast_path_gradcam']:.0f} ms", f"≤ 200 ms ({saliency['speedup_fast_vs_gradcam']:.1f}× the library)"),
            ("saliency map 500×500, forward-only Grad-CAM++ through the frozen copy (the gradcam_pp default)",
             f"{ms['fast_path_gradcam_pp']:.0f} ms", f"{ms['pytorch_grad_cam_gradcam_pp'] / ms['fast_path_gradcam_pp']:.1f}× the library"),
        ]
    gym = report.get("bench_gym")
    if gym:
        run_ms = statistics.median(e["run_ms_per_decision"] for e in gym["episodes"])
        out += [
            (f"NF episode on {gym['map']}, wall time per decision through `explorekit run` (median of 3 seeds, "
             f"load average {gym.get('load_average_1min_at_start', 0):.0f} on the machine at the start)", f"{run_ms:.1f} ms", ""),
            ("the same episode stepped through the Gymnasium environment, observation with the map image (the default)",
             f"{gym['env_over_run_with_map'] - 1:+.0%}", "≤ +10 %"),
            ("the same, observation without the map image (`include_map=False`)",
             f"{gym['env_over_run_features_only'] - 1:+.0%}", "≤ +10 %"),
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


def profile(title: str, episode: dict[str, Any]) -> list[str]:
    """Where one episode's wall time went, per component, largest first."""
    timings = episode["timings_s"]
    total = episode["wall_time_s"]
    lines = [f"**{title}**: {episode['decisions']} decisions, {episode['sim_time_s']:.0f} simulated s in "
             f"{total:.1f} wall s ({episode['sim_time_s'] / total:.0f}× real time), peak RSS {episode.get('peak_rss_mb', 0):.0f} MB.",
             "", "| component | wall s | share | ms per decision |", "|---|---|---|---|"]
    for name, seconds in sorted(timings.items(), key=lambda kv: -kv[1]):
        lines.append(f"| {COMPONENT_NAMES.get(name, name)} | {seconds:.2f} | {100 * seconds / total:.0f} % | "
                     f"{1000 * seconds / max(1, episode['decisions']):.1f} |")
    return lines + [""]


def profiles(report: dict[str, Any]) -> str:
    """The per-component profiles and the scaling fit, as Markdown for benchmarks/README.md."""
    machine = report.get("machine", {})
    lines = [f"Measured on {machine.get('cpu', '?')}, {machine.get('cores', '?')} cores; numba kernels and OpenCV "
             "on one thread, torch on the default threads.", ""]
    engine = report.get("bench_engine", {})
    if engine.get("nf_episodes"):
        lines += profile("NF, kth_50052750, seed 0", engine["nf_episodes"][0])
    if engine.get("nf_s_minus2_gradcam"):
        lines += profile("NF+S(−2), Grad-CAM and the cnn criterion as configured, kth_50052750, seed 0", engine["nf_s_minus2_gradcam"])
    if engine.get("nf_s_minus2_gradcam_every_decision"):
        lines += profile("NF+S(−2), Grad-CAM and the cnn criterion at every decision, kth_50052750, seed 0",
                         engine["nf_s_minus2_gradcam_every_decision"])
    scaling = report.get("bench_scaling")
    if scaling:
        largest = max(scaling["episodes"], key=lambda m: m["reachable_cells"])
        episode = {**largest, "timings_s": {k: v * largest["decisions"] / 1000 for k, v in largest["ms_per_decision"].items()}}
        lines += profile(f"NF+S(−2), Grad-CAM at every decision, {largest['map']} (the largest map), seed 0", episode)
        covered = scaling.get("exponents_vs_covered_cells", {})
        lines += ["**Scaling** (`bench_scaling`, one whole NF+S(−2) Grad-CAM episode per bundled map; "
                  "`scaling.png`): fitted exponent of ms per decision "
                  "against reachable cells, and against the cells covered when the episode stopped.", "",
                  "| component | exponent (reachable) | exponent (covered) |", "|---|---|---|"]
        lines += [f"| {COMPONENT_NAMES.get(k, k)} | {v:.2f} | {covered.get(k) or float('nan'):.2f} |"
                  for k, v in scaling["exponents"].items() if v is not None]
        episodes = scaling["episodes"]
        cells = [m["reachable_cells"] for m in episodes]
        per_candidate = fit_exponent(cells, [m["ms_per_decision"]["snap"] / m["frontiers_per_decision"] for m in episodes])
        candidates = fit_exponent(cells, [m["frontiers_per_decision"] for m in episodes])
        if per_candidate is not None and candidates is not None:
            lines += ["", f"Snapping works per candidate frontier: its cost per candidate fits an exponent of "
                          f"{per_candidate:.2f}, and the number of candidates per decision one of {candidates:.2f} "
                          "(larger buildings have more frontiers open at once)."]
        lines += ["", "| map | shape | reachable cells | covered at stop | decisions | candidate frontiers per decision | real-time factor "
                      "| ms per decision (distance / masks + chains / snap / saliency) |",
                  "|---|---|---|---|---|---|---|---|"]
        for m in sorted(scaling["episodes"], key=lambda m: m["reachable_cells"]):
            ms = m["ms_per_decision"]
            lines.append(f"| {m['map']} | {m['shape'][0]}×{m['shape'][1]} | {m['reachable_cells']} | {m.get('covered_cells', '?')} "
                         f"| {m['decisions']} | "
                         f"{m.get('frontiers_per_decision', float('nan')):.1f} | {m['real_time_factor']:.0f}× | {ms['distance']:.1f} / "
                         f"{ms['inflate'] + ms['frontiers']:.1f} / {ms['snap']:.2f} / {ms['saliency']:.1f} |")
        lines += ["", "![scaling](scaling.png)"]
    return "\n".join(lines)


def _replace(path: Path, start: str, end: str, body: str) -> None:
    text = path.read_text()
    if start in text and end in text:
        block = f"{start}\n{body}\n{end}"
        path.write_text(re.sub(re.escape(start) + ".*?" + re.escape(end), lambda _: block, text, flags=re.S))


def update_readme() -> None:
    """The table in README.md and the profiles in benchmarks/README.md, from ``benchmarks/results.json``."""
    report = json.loads((ROOT / "benchmarks" / "results.json").read_text())
    _replace(ROOT / "README.md", START, END, table(report))
    _replace(ROOT / "benchmarks" / "README.md", PROFILE_START, PROFILE_END, profiles(report))


if __name__ == "__main__":
    update_readme()
