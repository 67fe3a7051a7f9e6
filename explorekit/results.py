"""A run's result and its files on disk: ``result.json``, ``curve.csv`` and ``decisions.jsonl``.

These files are written before any tracking backend is called, so a tracking failure loses nothing;
``load_result`` reads them back, which is how reports and ``explorekit sync`` see finished runs.
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from explorekit.engine.metrics import CoverageCurve

RESULT_FILE = "result.json"
CURVE_FILE = "curve.csv"
DECISIONS_FILE = "decisions.jsonl"
SCHEMA_VERSION = 1


@dataclass(frozen=True)
class DecisionRecord:
    """One decision: when it was taken, what was chosen and the terms of its utility.

    ``termination_scores`` holds, per criterion that scores maps (``protocols.ScoringCriterion``, like
    ``cnn``'s P(explored)), its score of the map this decision was taken on: the trace behind T̄.
    ``saliency_areas``, ``saliency_area_fractions`` and ``saliency_all_zero`` describe the saliency map
    the decision used (``saliency.area_structure``), ``saliency_distinct_values`` how many different
    S(f) its frontiers got; ``None`` / empty without a saliency provider.
    """

    decision: int
    time_s: float
    distance_m: float
    coverage: float
    frontiers: int
    unreachable: int
    goal_frontier: int | None
    goal_cell: tuple[int, int] | None
    utility: float | None
    terms: dict[str, float] = field(default_factory=dict)
    reached: bool | None = None
    termination_scores: dict[str, float] = field(default_factory=dict)
    saliency_areas: int | None = None
    saliency_area_fractions: list[float] = field(default_factory=list)
    saliency_all_zero: bool | None = None
    saliency_distinct_values: int | None = None


@dataclass(frozen=True, eq=False)
class RunResult:
    """Everything an episode produced. ``status`` is the reason it ended; ``error`` the traceback if it failed."""

    map_id: str
    seed: int
    status: str
    reason: str
    curve: CoverageCurve
    a_x: dict[str, float | None]
    t_bar: float | None
    triggers: dict[str, float | None]
    path_length_m: float
    sim_time_s: float
    wall_time_s: float
    decisions: int
    unreachable_skipped: int
    blacklisted: int
    timings_s: dict[str, float]
    config: dict[str, Any]
    trajectory: np.ndarray
    saliency_values: list[float] = field(default_factory=list)
    error: str | None = None
    peak_rss_mb: float = 0.0  # the process's peak resident memory so far (a sweep worker's, across its jobs)
    reachable_m2: float = 0.0  # the area that coverage is measured against
    saliency_structure: dict[str, float] = field(default_factory=dict)  # explorekit.nn.saliency_stats.summarise_saliency

    @property
    def final_coverage(self) -> float:
        return self.curve.final_coverage

    def summary(self) -> dict[str, Any]:
        """The JSON-ready part of the result (everything but the curve and the trajectory)."""
        return {
            "schema": SCHEMA_VERSION,
            "map_id": self.map_id,
            "seed": self.seed,
            "status": self.status,
            "reason": self.reason,
            "final_coverage": self.final_coverage,
            "a_x": self.a_x,
            "t_bar": self.t_bar,
            "triggers": self.triggers,
            "path_length_m": self.path_length_m,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "decisions": self.decisions,
            "unreachable_skipped": self.unreachable_skipped,
            "blacklisted": self.blacklisted,
            "timings_s": self.timings_s,
            "peak_rss_mb": self.peak_rss_mb,
            "reachable_m2": self.reachable_m2,
            "saliency_values": self.saliency_values,
            "saliency_structure": self.saliency_structure,
            "config": self.config,
            "error": self.error,
        }


def format_table(result: RunResult) -> str:
    """The A_x table of one run, with T̄, path length and wall time, as the CLI prints it."""
    def cell(value: float | None) -> str:
        return "never" if value is None else f"{value:.1f}"

    heads = list(result.a_x) + ["T_bar", "path (m)", "wall (s)"]
    values = [cell(v) for v in result.a_x.values()] + [cell(result.t_bar), f"{result.path_length_m:.1f}", f"{result.wall_time_s:.2f}"]
    widths = [max(len(h), len(v)) for h, v in zip(heads, values)]
    line = lambda items: "  ".join(item.rjust(w) for item, w in zip(items, widths))  # noqa: E731
    speed = result.sim_time_s / result.wall_time_s if result.wall_time_s > 0 else float("inf")
    return "\n".join([
        f"map {result.map_id}  seed {result.seed}  status {result.status}  coverage {100 * result.final_coverage:.2f}%  "
        f"sim {result.sim_time_s:.1f} s  ({speed:.0f}x real time)",
        line(heads),
        line(values),
        "A_x: simulated seconds to cover x% of the reachable area.",
    ])


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot serialise {type(value).__name__}")


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_curve(curve: CoverageCurve, path: Path) -> None:
    """``curve.csv``: time_s, distance_m, coverage, one row per scan, written with fixed precision."""
    lines = ["time_s,distance_m,coverage"]
    lines += [f"{t:.4f},{d:.4f},{c:.6f}" for t, d, c in zip(curve.time_s, curve.distance_m, curve.coverage)]
    _atomic_write(path, "\n".join(lines) + "\n")


def read_curve(path: Path) -> CoverageCurve:
    with path.open() as handle:
        rows = list(csv.DictReader(handle))
    return CoverageCurve(
        np.array([float(r["time_s"]) for r in rows]),
        np.array([float(r["distance_m"]) for r in rows]),
        np.array([float(r["coverage"]) for r in rows]),
    )


def write_decisions(records: list[DecisionRecord], path: Path) -> None:
    """``decisions.jsonl``: one JSON object per decision."""
    text = "".join(json.dumps(asdict(r), default=_json_default, allow_nan=False) + "\n" for r in records)
    _atomic_write(path, text)


def read_decisions(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines() if line]


def write_result(
    result: RunResult, output_dir: Path, decisions: list[DecisionRecord], extra: dict[str, Any] | None = None
) -> Path:
    """Write the curve, the decision log and, last, ``result.json`` (its presence marks a finished run).

    ``extra`` adds keys to ``result.json``, such as the job's config key.
    """
    output_dir.mkdir(parents=True, exist_ok=True)
    write_curve(result.curve, output_dir / CURVE_FILE)
    write_decisions(decisions, output_dir / DECISIONS_FILE)
    np.save(output_dir / "trajectory.npy", result.trajectory)
    summary = {**result.summary(), **(extra or {})}
    _atomic_write(output_dir / RESULT_FILE, json.dumps(_finite(summary), default=_json_default, indent=2) + "\n")
    return output_dir / RESULT_FILE


def rewrite_summary(output_dir: Path, summary: dict[str, Any]) -> Path:
    """Replace ``result.json`` with ``summary`` (atomically), leaving the curve and decision log as they are:
    how a sweep records, in a job's own partial record, that the scheduler killed the job."""
    path = output_dir / RESULT_FILE
    _atomic_write(path, json.dumps(_finite(summary), default=_json_default, indent=2) + "\n")
    return path


def failed_result(config: dict[str, Any], reason: str, error: str) -> RunResult:
    """The result of a job that failed before its episode could run (bad input, a crash in setup)."""
    map_section = config.get("map") or {}
    empty = CoverageCurve(np.zeros(0), np.zeros(0), np.zeros(0))
    return RunResult(
        map_id=str(map_section.get("id") or map_section.get("path") or "unknown"),
        seed=int(config.get("seed", 0) or 0),
        status="failed",
        reason=reason,
        curve=empty,
        a_x=empty.a_table(),
        t_bar=None,
        triggers={},
        path_length_m=0.0,
        sim_time_s=0.0,
        wall_time_s=0.0,
        decisions=0,
        unreachable_skipped=0,
        blacklisted=0,
        timings_s={},
        config=config,
        trajectory=np.zeros((0, 2)),
        error=error,
    )


def _finite(value: Any) -> Any:
    """Replace NaN/inf by None so that result.json stays strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def load_result(output_dir: Path) -> dict[str, Any]:
    """The parsed ``result.json`` of a run folder; raises FileNotFoundError when the run is incomplete."""
    return json.loads((Path(output_dir) / RESULT_FILE).read_text())
