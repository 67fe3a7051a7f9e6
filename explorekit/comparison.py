"""Table I from a set of runs: per environment and configuration, mean ± std of A_x and mean T̄;
best per strategy family and best overall; and, beyond the paper, each +S(β) against its base
strategy with a 95 % bootstrap confidence interval and a Mann–Whitney U p-value.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from explorekit.metrics import A_LEVELS

COLUMNS: tuple[str, ...] = tuple(f"A_{x}" for x in A_LEVELS) + ("T_bar",)
STRATEGY_LABELS = {"nf": "NF", "ig": "IG", "ig_star": "IG*"}


class ReportError(ValueError):
    """Runs that cannot make a table: none at all, or a sweep that mixes maps across configurations."""


@dataclass(frozen=True)
class RunRow:
    """What the table needs of one run."""

    run_id: str
    map_id: str
    label: str
    seed: int
    status: str
    values: dict[str, float | None]
    curve_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    curve_c: np.ndarray = field(default_factory=lambda: np.zeros(0))
    end_s: float | None = None  # the run's final simulated time
    saliency: dict[str, float] = field(default_factory=dict)  # explorekit.saliency_stats.summarise_saliency


def label_for(strategy: str, beta: float) -> str:
    """The paper's name of a configuration: NF, NF+S(-2), IG+S(4), IG*…"""
    base = STRATEGY_LABELS.get(strategy, strategy)
    return base if beta == 0 else f"{base}+S({beta:g})"


def family(label: str) -> str:
    return label.split("+S(")[0]


@dataclass(frozen=True)
class Cell:
    """mean ± std of one column for one configuration, over its runs (None where no run reached it)."""

    mean: float | None
    std: float | None
    n: int
    best_in_family: bool = False
    best_overall: bool = False


@dataclass(frozen=True)
class Table:
    """``cells[env][label][column]``; envs and labels in display order; failed runs listed apart."""

    envs: list[str]
    labels: dict[str, list[str]]
    cells: dict[str, dict[str, dict[str, Cell]]]
    failed: list[RunRow]
    runs: list[RunRow]


def _label_order(label: str) -> tuple[int, int, float, str]:
    """Paper order: NF, IG, IG*, then others; base first, positive β ascending, negative β last; then by name."""
    families = ["NF", "IG", "IG*"]
    head = family(label)
    match = re.search(r"\+S\((-?[0-9.]+)\)", label)
    beta = float(match.group(1)) if match else 0.0
    rank = families.index(head) if head in families else len(families)
    return rank, 0 if beta == 0 else (1 if beta > 0 else 2), abs(beta), label


def _mark_best(cells: dict[str, dict[str, Cell]], labels: list[str]) -> None:
    for column in COLUMNS:
        means = {lab: cells[lab][column].mean for lab in labels if cells[lab][column].mean is not None}
        if not means:
            continue
        overall = min(means.values())
        by_family: dict[str, float] = {}
        for lab, value in means.items():
            by_family[family(lab)] = min(value, by_family.get(family(lab), math.inf))
        for lab, value in means.items():
            old = cells[lab][column]
            cells[lab][column] = Cell(old.mean, old.std, old.n, value == by_family[family(lab)], value == overall)


def build_table(rows: list[RunRow]) -> Table:
    """Group finished runs by (map, configuration), in seed order; refuse an empty set or one that mixes maps."""
    if not rows:
        raise ReportError("no runs to report: the experiment or sweep holds no run")
    # One canonical order, whatever order the runs were found in (sweeps finish jobs in varying order):
    # means and bootstrap draws then do not depend on it, and equal results tie exactly.
    rows = sorted(rows, key=lambda r: (r.map_id, r.label, r.seed, r.run_id))
    done = [r for r in rows if r.status != "failed"]
    failed = [r for r in rows if r.status == "failed"]
    if not done:
        raise ReportError(f"all {len(failed)} runs failed; nothing to tabulate (see the failed jobs' result.json)")
    maps_per_label: dict[str, set[str]] = {}
    for r in done:
        maps_per_label.setdefault(r.label, set()).add(r.map_id)
    distinct = {frozenset(m) for m in maps_per_label.values()}
    if len(distinct) > 1:
        detail = "; ".join(f"{lab}: {', '.join(sorted(m))}" for lab, m in sorted(maps_per_label.items()))
        raise ReportError(f"the sweep mixes maps across configurations, so rows are not comparable ({detail})")
    envs = sorted({r.map_id for r in done})
    labels: dict[str, list[str]] = {}
    cells: dict[str, dict[str, dict[str, Cell]]] = {}
    for env in envs:
        env_rows = [r for r in done if r.map_id == env]
        labels[env] = sorted({r.label for r in env_rows}, key=_label_order)
        cells[env] = {}
        for lab in labels[env]:
            group = [r for r in env_rows if r.label == lab]
            cells[env][lab] = {}
            for column in COLUMNS:
                values = [r.values.get(column) for r in group]
                present = np.array([v for v in values if v is not None], dtype=float)
                mean = float(present.mean()) if present.size else None
                std = float(present.std(ddof=1)) if present.size > 1 else (0.0 if present.size else None)
                cells[env][lab][column] = Cell(mean, std, int(present.size))
        _mark_best(cells[env], labels[env])
    return Table(envs, labels, cells, failed, done)


@dataclass(frozen=True)
class Comparison:
    """One +S(β) configuration against its base strategy on one map and one column."""

    env: str
    label: str
    base: str
    column: str
    diff: float
    ci_low: float
    ci_high: float
    p_value: float
    n: int
    n_base: int


def bootstrap_ci(a: np.ndarray, b: np.ndarray, rng: np.random.Generator, resamples: int = 10000) -> tuple[float, float]:
    """95 % percentile bootstrap interval of mean(a) − mean(b), resampling each group independently."""
    ia = rng.integers(0, len(a), size=(resamples, len(a)))
    ib = rng.integers(0, len(b), size=(resamples, len(b)))
    diffs = a[ia].mean(axis=1) - b[ib].mean(axis=1)
    low, high = np.percentile(diffs, [2.5, 97.5])
    return float(low), float(high)


def compare_to_base(table: Table, seed: int = 0) -> list[Comparison]:
    """Every +S(β) against its base (NF, IG or IG*) on the same map, for every A_x column."""
    from scipy.stats import mannwhitneyu

    rng = np.random.default_rng(seed)
    out: list[Comparison] = []
    for env in table.envs:
        env_rows = [r for r in table.runs if r.map_id == env]
        for lab in table.labels[env]:
            base = family(lab)
            if lab == base or base not in table.labels[env]:
                continue
            for column in COLUMNS[:-1]:
                a = np.array([r.values[column] for r in env_rows if r.label == lab and r.values.get(column) is not None])
                b = np.array([r.values[column] for r in env_rows if r.label == base and r.values.get(column) is not None])
                if len(a) < 2 or len(b) < 2:
                    continue
                low, high = bootstrap_ci(a, b, rng)
                p = float(mannwhitneyu(a, b, alternative="two-sided").pvalue)
                out.append(Comparison(env, lab, base, column, float(a.mean() - b.mean()), low, high, p, len(a), len(b)))
    return out


@dataclass(frozen=True)
class TerminationTiming:
    """When the learned criterion fired, against A_90 and the run's end, over one configuration's runs.

    The classifier should say ``explored`` once the map is nearly complete: after A_90 and before the
    run ends. ``never`` counts runs where it never did, ``early`` those where T̄ < A_90.
    """

    env: str
    label: str
    runs: int
    never: int
    early: int
    in_window: int
    median_lag_s: float | None  # median of T̄ − A_90 over the runs that have both


def termination_timing(table: Table) -> list[TerminationTiming]:
    """T̄ against A_90 and the end of each run, per map and configuration (runs that recorded T̄ at all)."""
    out = []
    for env in table.envs:
        for lab in table.labels[env]:
            group = [r for r in table.runs if r.map_id == env and r.label == lab]
            never = early = in_window = 0
            lags = []
            for r in group:
                t_bar, a90 = r.values.get("T_bar"), r.values.get("A_90")
                if t_bar is None:
                    never += 1
                    continue
                if a90 is not None:
                    lags.append(t_bar - a90)
                if a90 is None or t_bar < a90:
                    early += a90 is not None
                elif r.end_s is None or t_bar <= r.end_s:
                    in_window += 1
            out.append(TerminationTiming(env, lab, len(group), never, early, in_window,
                                         float(np.median(lags)) if lags else None))
    return out
