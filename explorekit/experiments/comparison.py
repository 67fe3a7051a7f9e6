"""Table I from a set of runs: per environment and configuration, mean ± std of A_x and mean T̄;
best per strategy family and best overall; and, beyond the paper, each +S(β) against its base
strategy with a 95 % bootstrap confidence interval and a Mann–Whitney U p-value.

The paper's own Table I (``data/paper_table1.csv``) is read beside ours. Our buildings are not the
paper's environments, so its findings are judged on directions and changes relative to each base
strategy (``judge_findings``), never on absolute seconds. Also here: what stopping at T̄ would have
left and saved (``termination_savings``) and the A_x of a β sweep against β (``beta_sweeps``).
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from explorekit.engine.metrics import A_LEVELS

COLUMNS: tuple[str, ...] = tuple(f"A_{x}" for x in A_LEVELS) + ("T_bar",)
A_COLUMNS: tuple[str, ...] = COLUMNS[:-1]
STRATEGY_LABELS = {"nf": "NF", "ig": "IG", "ig_star": "IG*"}
PAPER_TABLE = Path(__file__).resolve().parents[1] / "data" / "paper_table1.csv"
# The table1 buildings set against the paper's e1, e2 and e3 (by size and layout: conf/experiment/table1.yaml).
PAPER_ENVIRONMENTS = {"kth_50052750": "e1", "kth_50052748": "e2", "kth_50052752": "e3"}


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
    saliency: dict[str, float] = field(default_factory=dict)  # explorekit.nn.saliency_stats.summarise_saliency
    reachable_m2: float | None = None  # the area that coverage is measured against
    run_dir: str | None = None  # the run's folder, where its result.json was written
    saliency_provider: str = "none"  # the run's saliency.name


def label_for(strategy: str, beta: float) -> str:
    """The paper's name of a configuration: NF, NF+S(-2), IG+S(4), IG*…"""
    base = STRATEGY_LABELS.get(strategy, strategy)
    return base if beta == 0 else f"{base}+S({beta:g})"


def family(label: str) -> str:
    return label.split("+S(")[0]


def parse_label(label: str) -> tuple[str, float] | None:
    """``"NF+S(-0.5)"`` → ``("NF", -0.5)``, ``"IG"`` → ``("IG", 0.0)``; None for any other label (a suffix,
    another strategy), so that only plain +S(β) configurations are read as points of a β sweep."""
    match = re.fullmatch(r"(NF|IG\*?)(?:\+S\((-?[0-9]+(?:\.[0-9]+)?)\))?", label)
    if match is None:
        return None
    return match.group(1), float(match.group(2) or 0.0)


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
        members: dict[str, int] = {}
        for lab, value in means.items():
            by_family[family(lab)] = min(value, by_family.get(family(lab), math.inf))
            members[family(lab)] = members.get(family(lab), 0) + 1
        for lab, value in means.items():
            old = cells[lab][column]
            # Best in its family only means something where the family has more than one configuration.
            in_family = members[family(lab)] > 1 and value == by_family[family(lab)]
            cells[lab][column] = Cell(old.mean, old.std, old.n, in_family, value == overall)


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
    base_mean: float

    @property
    def relative(self) -> float:
        """The difference of means as a share of the base strategy's mean: what compares across buildings."""
        return self.diff / self.base_mean


def _resampled_means(a: np.ndarray, rng: np.random.Generator, resamples: int) -> np.ndarray:
    return a[rng.integers(0, len(a), size=(resamples, len(a)))].mean(axis=1)


def bootstrap_ci(a: np.ndarray, b: np.ndarray, rng: np.random.Generator, resamples: int = 10000) -> tuple[float, float]:
    """95 % percentile bootstrap interval of mean(a) − mean(b), resampling each group independently."""
    diffs = _resampled_means(a, rng, resamples) - _resampled_means(b, rng, resamples)
    low, high = np.percentile(diffs, [2.5, 97.5])
    return float(low), float(high)


def bootstrap_mean_ci(a: np.ndarray, rng: np.random.Generator, resamples: int = 10000) -> tuple[float, float]:
    """95 % percentile bootstrap interval of mean(a)."""
    low, high = np.percentile(_resampled_means(a, rng, resamples), [2.5, 97.5])
    return float(low), float(high)


def compare_to_base(table: Table, seed: int = 0) -> list[Comparison]:
    """Every +S(β) against its base (NF, IG or IG*) on the same map, for every A_x column."""
    rng = np.random.default_rng(seed)
    out: list[Comparison] = []
    for env in table.envs:
        for lab in table.labels[env]:
            base = family(lab)
            if lab != base and base in table.labels[env]:
                out += _compare(table, env, lab, base, rng)
    return out


def compare_pair(table: Table, label: str, other: str, seed: int = 0) -> list[Comparison]:
    """``label`` against ``other`` (any two configurations, e.g. NF and IG) on every map that ran both, for
    every A_x column; a label that no run has is a ``ReportError`` listing those that exist."""
    known = sorted({lab for env in table.envs for lab in table.labels[env]}, key=_label_order)
    for name in (label, other):
        if name not in known:
            raise ReportError(f"--compare: no runs labelled {name!r}; configurations: {', '.join(known)}")
    rng = np.random.default_rng(seed)
    envs = [env for env in table.envs if label in table.labels[env] and other in table.labels[env]]
    if not envs:
        raise ReportError(f"--compare: {label} and {other} never ran on the same map")
    return [c for env in envs for c in _compare(table, env, label, other, rng)]


def _compare(table: Table, env: str, label: str, base: str, rng: np.random.Generator) -> list[Comparison]:
    """``label`` against ``base`` on ``env``: difference of means, its 95 % bootstrap interval and the two-sided
    Mann–Whitney U p-value, per A_x column that both reached in at least two runs."""
    from scipy.stats import mannwhitneyu

    env_rows = [r for r in table.runs if r.map_id == env]
    out = []
    for column in A_COLUMNS:
        a = np.array([r.values[column] for r in env_rows if r.label == label and r.values.get(column) is not None])
        b = np.array([r.values[column] for r in env_rows if r.label == base and r.values.get(column) is not None])
        if len(a) < 2 or len(b) < 2:
            continue
        low, high = bootstrap_ci(a, b, rng)
        p = float(mannwhitneyu(a, b, alternative="two-sided").pvalue)
        out.append(Comparison(env, label, base, column, float(a.mean() - b.mean()), low, high, p, len(a), len(b), float(b.mean())))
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


@dataclass(frozen=True)
class PaperCell:
    """One cell of the paper's Table I: mean and std over its runs (None where it prints "-")."""

    mean: float | None
    std: float | None
    source: str


# (paper environment, configuration, metric) → cell
PaperTable = dict[tuple[str, str, str], PaperCell]
PAPER_FIELDS = ("table", "environment", "configuration", "metric", "value", "std", "source")


def _number(text: str, where: str) -> float | None:
    if not text.strip():
        return None
    try:
        return float(text)
    except ValueError:
        raise ReportError(f"{where}: {text!r} is not a number") from None


def load_paper_table(path: Path = PAPER_TABLE) -> PaperTable:
    """The transcribed Table I; a missing column, a row of the wrong length, an unknown metric, a duplicate
    cell or a bad number is an error naming the file and line."""
    with path.open(newline="") as handle:
        reader = csv.DictReader(handle)
        missing = [name for name in PAPER_FIELDS if name not in (reader.fieldnames or [])]
        if missing:
            raise ReportError(f"{path}: missing column(s) {', '.join(missing)}; expected {', '.join(PAPER_FIELDS)}")
        table: PaperTable = {}
        for line, row in enumerate(reader, start=2):
            where = f"{path}:{line}"
            if None in row or None in row.values():
                count = sum(v is not None for k, v in row.items() if k is not None) + len(row.get(None) or [])
                raise ReportError(f"{where}: {count} fields where the header has {len(reader.fieldnames)} "
                                  "(a decimal comma left unquoted?)")
            if row["metric"] not in COLUMNS:
                raise ReportError(f"{where}: unknown metric {row['metric']!r}; expected one of {', '.join(COLUMNS)}")
            key = (row["environment"], row["configuration"], row["metric"])
            if key in table:
                raise ReportError(f"{where}: a second cell for {'/'.join(key)}")
            table[key] = PaperCell(_number(row["value"], where), _number(row["std"], where), row["source"])
    return table


def paper_cell(paper: PaperTable, env: str, label: str, column: str) -> PaperCell | None:
    """The paper's cell for our map ``env``, through the environment it is set against; None without one."""
    paired = PAPER_ENVIRONMENTS.get(env)
    return paper.get((paired, label, column)) if paired else None


def paper_change(paper: PaperTable, paper_env: str, label: str, column: str) -> float | None:
    """The paper's change of ``label`` against its base strategy in ``paper_env``: (mean − base) / base."""
    cell, base = paper.get((paper_env, label, column)), paper.get((paper_env, family(label), column))
    if cell is None or base is None or cell.mean is None or not base.mean:
        return None
    return (cell.mean - base.mean) / base.mean


@dataclass(frozen=True)
class PaperCoverage:
    """The coverage the paper's mean A_x curve gives at a time: between levels ``low`` and ``high``
    (fractions), ``estimate`` linear between them; None past A_99, where the paper's curve stops."""

    low: float
    high: float
    estimate: float | None


def paper_coverage_at(t: float, times: dict[int, float]) -> PaperCoverage | None:
    """Place ``t`` on the curve through (0 s, 0 %) and the mean A_x (``{x: seconds}``), between the highest
    level reached by ``t`` and the first higher level not reached (printed means are not always in order)."""
    if not times:
        return None
    levels = sorted(times)
    reached = [x for x in levels if times[x] <= t]
    low, t_low = (reached[-1], times[reached[-1]]) if reached else (0, 0.0)
    later = [x for x in levels if x > low and times[x] > t]
    if not later:
        return PaperCoverage(low / 100, 1.0, None)
    high = later[0]
    estimate = low + (high - low) * (t - t_low) / (times[high] - t_low)
    return PaperCoverage(low / 100, high / 100, estimate / 100)


REPRODUCES, CONTRADICTS, CANNOT_TELL = "reproduces", "contradicts", "cannot tell"
ALPHA = 0.05  # a cell decides only with a Mann–Whitney p below this and a 95 % interval on one side of 0
NO_GAIN_MARGIN = 0.05  # "no gain": the whole 95 % interval above −5 % of the base strategy's mean
EARLY_COLUMNS = ("A_30", "A_50", "A_70", "A_90")


@dataclass(frozen=True)
class Finding:
    """A claim of the paper: the +S(β) configurations of ``base`` whose β ``accepts`` takes, against
    ``base`` on ``columns``, reach those levels sooner (``expects="faster"``) or not sooner (``"no_gain"``)."""

    claim: str
    base: str
    configurations: str
    accepts: Callable[[float], bool]
    columns: tuple[str, ...]
    expects: str


FINDINGS: tuple[Finding, ...] = (
    Finding("NF+S(−2) shortens A_99", "NF", "NF+S(-2)", lambda beta: beta == -2, ("A_99",), "faster"),
    Finding("NF+S(1) is faster early and up to A_90", "NF", "NF+S(1)", lambda beta: beta == 1, EARLY_COLUMNS, "faster"),
    Finding("IG+S(β) is faster early and up to A_90", "IG", "IG+S(β), β > 0", lambda beta: beta > 0, EARLY_COLUMNS, "faster"),
    Finding("IG*+S brings no gain", "IG*", "IG*+S(β), β > 0", lambda beta: beta > 0, A_COLUMNS, "no_gain"),
)


def cell_verdict(c: Comparison, expects: str) -> str:
    """One comparison's verdict on a claim: "faster" is reproduced by a significant speed-up (interval
    below 0, p < ALPHA) and contradicted by a significant slow-down; "no_gain" is contradicted by a
    significant speed-up and reproduced by an interval that rules out any gain beyond NO_GAIN_MARGIN."""
    sooner = c.ci_high < 0 and c.p_value < ALPHA
    if expects == "faster":
        if sooner:
            return REPRODUCES
        return CONTRADICTS if c.ci_low > 0 and c.p_value < ALPHA else CANNOT_TELL
    if expects == "no_gain":
        if sooner:
            return CONTRADICTS
        return REPRODUCES if c.ci_low > -NO_GAIN_MARGIN * c.base_mean else CANNOT_TELL
    raise ValueError(f"unknown expectation {expects!r}: 'faster' or 'no_gain'")


def combine(verdicts: list[str]) -> str:
    """Cells that decide all one way give that verdict; none deciding, or cells that disagree, cannot tell."""
    decided = {v for v in verdicts if v != CANNOT_TELL}
    return decided.pop() if len(decided) == 1 else CANNOT_TELL


@dataclass(frozen=True)
class CellVerdict:
    """One comparison a finding covers, its verdict and the paper's change in the paired environment."""

    comparison: Comparison
    verdict: str
    paper_change: float | None


@dataclass(frozen=True)
class FindingVerdict:
    """A finding judged over every cell it covers: overall, per map, and the cell behind the verdict."""

    finding: Finding
    verdict: str
    cells: list[CellVerdict]
    by_env: dict[str, str]

    @property
    def evidence(self) -> CellVerdict | None:
        """The cell with the lowest p-value among those giving the verdict (among all cells if none decides)."""
        backing = [c for c in self.cells if c.verdict == self.verdict] or self.cells
        return min(backing, key=lambda c: (c.comparison.p_value, c.comparison.env)) if backing else None


def finding_cells(finding: Finding, comparisons: list[Comparison]) -> list[Comparison]:
    """The comparisons a finding covers: its configurations against its base, on its columns."""
    out = []
    for c in comparisons:
        parsed = parse_label(c.label)
        if parsed and parsed[0] == finding.base and c.base == finding.base and finding.accepts(parsed[1]) \
                and c.column in finding.columns:
            out.append(c)
    return out


def judge_findings(comparisons: list[Comparison], paper: PaperTable) -> list[FindingVerdict]:
    """Every finding of FINDINGS with its verdict; one without any comparison (no runs) cannot tell."""
    out = []
    for finding in FINDINGS:
        cells = []
        for c in finding_cells(finding, comparisons):
            paired = PAPER_ENVIRONMENTS.get(c.env)
            cells.append(CellVerdict(c, cell_verdict(c, finding.expects),
                                     paper_change(paper, paired, c.label, c.column) if paired else None))
        envs = sorted({c.comparison.env for c in cells})
        by_env = {env: combine([c.verdict for c in cells if c.comparison.env == env]) for env in envs}
        out.append(FindingVerdict(finding, combine([c.verdict for c in cells]), cells, by_env))
    return out


@dataclass(frozen=True)
class TerminationSaving:
    """What stopping at T̄ would have left and saved, over one configuration's runs that have a T̄.

    ``coverage`` and ``unknown_m2`` are means at T̄; ``saved_s`` and ``saved_share`` the means of end − T̄
    and of (end − T̄) / end; ``before_a99_s`` the mean of A_99 − T̄ (positive: T̄ came first). The paper
    reports no run ends, so its figures are its mean T̄, the coverage its mean A_x curve gives there
    (``PaperCoverage``), its mean A_99 and mean A_99 − mean T̄ (``paper_saved_s``).
    """

    env: str
    label: str
    runs: int
    coverage: float | None
    unknown_m2: float | None
    saved_s: float | None
    saved_share: float | None
    before_a99_s: float | None
    paper_t_bar: float | None
    paper_coverage: PaperCoverage | None
    paper_saved_s: float | None
    paper_a99: float | None


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def termination_savings(table: Table, paper: PaperTable) -> list[TerminationSaving]:
    """Coverage, unknown reachable area and time left at T̄, per map and configuration, beside the paper's."""
    out = []
    for env in table.envs:
        for lab in table.labels[env]:
            group = [r for r in table.runs if r.map_id == env and r.label == lab and r.values.get("T_bar") is not None]
            coverage, unknown, saved, share, before = [], [], [], [], []
            for r in group:
                t_bar = r.values["T_bar"]
                if r.curve_t.size:
                    covered = float(np.interp(t_bar, r.curve_t, r.curve_c))
                    coverage.append(covered)
                    if r.reachable_m2:
                        unknown.append((1.0 - covered) * r.reachable_m2)
                if r.end_s:
                    saved.append(r.end_s - t_bar)
                    share.append((r.end_s - t_bar) / r.end_s)
                if r.values.get("A_99") is not None:
                    before.append(r.values["A_99"] - t_bar)
            t_cell, a99_cell = paper_cell(paper, env, lab, "T_bar"), paper_cell(paper, env, lab, "A_99")
            paper_t_bar = t_cell.mean if t_cell else None
            paper_a99 = a99_cell.mean if a99_cell else None
            times = {x: c.mean for x in A_LEVELS if (c := paper_cell(paper, env, lab, f"A_{x}")) and c.mean is not None}
            out.append(TerminationSaving(
                env, lab, len(group), _mean(coverage), _mean(unknown), _mean(saved), _mean(share), _mean(before),
                paper_t_bar, paper_coverage_at(paper_t_bar, times) if paper_t_bar is not None else None,
                paper_a99 - paper_t_bar if paper_t_bar is not None and paper_a99 is not None else None, paper_a99))
    return out


@dataclass(frozen=True)
class BetaPoint:
    """One configuration of a β sweep on one column: mean and 95 % bootstrap interval over its runs."""

    beta: float
    mean: float
    ci_low: float | None  # None with a single run
    ci_high: float | None
    n: int


def beta_sweeps(table: Table, columns: tuple[str, ...] = ("A_50", "A_90", "A_99"), seed: int = 0,
                min_betas: int = 3) -> dict[tuple[str, str], dict[str, list[BetaPoint]]]:
    """Per (map, strategy) with runs at ``min_betas`` or more β values: each column against β, β ascending.

    Only plain labels (``parse_label``) count; a β whose runs never reached a column has no point there.
    """
    rng = np.random.default_rng(seed)
    groups: dict[tuple[str, str], dict[float, list[RunRow]]] = {}
    for r in table.runs:
        parsed = parse_label(r.label)
        if parsed is not None:
            groups.setdefault((r.map_id, parsed[0]), {}).setdefault(parsed[1], []).append(r)
    out: dict[tuple[str, str], dict[str, list[BetaPoint]]] = {}
    for key in sorted(groups, key=lambda k: (k[0], _label_order(k[1]))):
        by_beta = groups[key]
        if len(by_beta) < min_betas:
            continue
        out[key] = {}
        for column in columns:
            points = []
            for beta in sorted(by_beta):
                values = np.array([r.values[column] for r in by_beta[beta] if r.values.get(column) is not None], dtype=float)
                if not values.size:
                    continue
                low, high = bootstrap_mean_ci(values, rng) if values.size > 1 else (None, None)
                points.append(BetaPoint(beta, float(values.mean()), low, high, int(values.size)))
            out[key][column] = points
    return out
