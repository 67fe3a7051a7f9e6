"""``explorekit report``: Table I with the paper's values beside ours, the progression plot, the +S(β)
statistics and the paper's findings judged on our runs, what stopping at T̄ would save, the β sweep and
the S(f) distribution, from an MLflow experiment or sweep; written as Markdown, LaTeX (booktabs), HTML
and PNG and logged to MLflow as the artifacts of a "report" run in the experiment `<experiment>-reports`.
"""

from __future__ import annotations

import argparse
import html
import json
import textwrap
from pathlib import Path

import numpy as np

from explorekit.experiments.comparison import (
    A_COLUMNS,
    ALPHA,
    CANNOT_TELL,
    COLUMNS,
    CONTRADICTS,
    NO_GAIN_MARGIN,
    PAPER_ENVIRONMENTS,
    REPRODUCES,
    BetaPoint,
    Comparison,
    FindingVerdict,
    PaperCell,
    PaperTable,
    ReportError,
    RunRow,
    Table,
    TerminationSaving,
    TerminationTiming,
    beta_sweeps,
    build_table,
    compare_pair,
    compare_to_base,
    family,
    judge_findings,
    label_for,
    load_paper_table,
    paper_cell,
    paper_change,
    termination_savings,
    termination_timing,
)
from explorekit.experiments.tracking import ensure_experiment, resolve_tracking_uri, tracking_client, with_retries
from explorekit.nn.saliency_stats import DEFAULT_BEFORE_COVERAGE, SUMMARY_KEYS
from explorekit.results import RESULT_FILE

HEADERS = {"T_bar": "T̄"}


def load_runs(uri: str, experiment: str, sweep_id: str | None = None) -> list[RunRow]:
    """Every ended episode run of ``experiment`` (optionally one sweep), with its A_x, T̄ and coverage curve;
    runs still RUNNING (a job at work, or one a crash left open) have no result yet."""
    client = tracking_client(uri)
    found = with_retries(lambda: client.get_experiment_by_name(experiment))
    if found is None:
        names = sorted(e.name for e in with_retries(lambda: client.search_experiments()))
        raise ReportError(f"no MLflow experiment named {experiment!r} at {uri}; experiments there: {', '.join(names) or '(none)'}")
    runs = [r for r in with_retries(lambda: client.search_runs([found.experiment_id], max_results=50000))
            if r.data.tags.get("report") != "true" and r.info.status != "RUNNING"]
    if sweep_id is not None:
        runs = [r for r in runs if r.data.tags.get("sweep_id") == sweep_id]
        if not runs:
            every_run = with_retries(lambda: client.search_runs([found.experiment_id]))
            sweeps = sorted({r.data.tags.get("sweep_id", "") for r in every_run} - {""})
            raise ReportError(f"sweep {sweep_id!r} has no runs in experiment {experiment!r}; sweeps there: {', '.join(sweeps) or '(none)'}")
    rows = []
    for run in runs:
        tags, params, metrics = run.data.tags, run.data.params, run.data.metrics
        label = tags.get("label") or label_for(params.get("strategy.name", "?"), float(params.get("beta", 0) or 0))
        history = with_retries(lambda rid=run.info.run_id: client.get_metric_history(rid, "coverage"))
        rows.append(RunRow(
            run_id=run.info.run_id,
            map_id=tags.get("map_id", "?"),
            label=label,
            seed=int(params.get("seed", 0)),
            status=tags.get("explorekit.status", "unknown"),
            values={c: metrics.get(c) for c in COLUMNS},
            curve_t=np.array([m.step for m in history], dtype=float),
            curve_c=np.array([m.value for m in history], dtype=float),
            end_s=metrics.get("sim_time_s"),
            saliency={key: metrics[f"saliency_{key}"] for key in SUMMARY_KEYS if f"saliency_{key}" in metrics},
            reachable_m2=metrics.get("reachable_m2"),
            run_dir=tags.get("run_dir"),
            saliency_provider=params.get("saliency.name", "none"),
        ))
    return rows


def _fmt(cell, digits: int = 1) -> str:
    if cell.mean is None:
        return "—"
    return f"{cell.mean:.{digits}f} ± {cell.std:.{digits}f}" if cell.std is not None else f"{cell.mean:.{digits}f}"


def _fmt_tbar(cell) -> str:
    return "—" if cell.mean is None else f"{cell.mean:.1f}"


def _fmt_cell(cell, column: str) -> str:
    return _fmt_tbar(cell) if column == "T_bar" else _fmt(cell)


def _pct(share: float | None) -> str:
    return "—" if share is None else f"{100 * share:+.0f} %"


def paper_rows(paper: PaperTable, env: str, label: str) -> list[PaperCell | None] | None:
    """The paper's cells of ``label`` in the environment ``env`` is set against, one per column; None when
    the paper has no such row (a building without a paper environment, a configuration it did not run)."""
    cells = [paper_cell(paper, env, label, column) for column in COLUMNS]
    return cells if any(c is not None for c in cells) else None


def _paper_text(cell: PaperCell | None, column: str) -> str:
    return "—" if cell is None else _fmt_cell(cell, column)


def _paper_note() -> str:
    pairs = ", ".join(f"{paper_env} for `{env}`" for env, paper_env in PAPER_ENVIRONMENTS.items())
    return (f"*paper eN* rows: the paper's Table I (mean ± std over its runs; `explorekit/data/paper_table1.csv`) "
            f"for the environment each building is set against ({pairs}); other buildings have none. The "
            "environments differ, so compare directions and changes against the base strategy, not seconds.")


def to_markdown(table: Table, paper: PaperTable | None = None) -> str:
    """Bold: best per strategy family (where the family has more than one configuration); bold italic: best
    overall in the environment (lower is better).
    Under each configuration the paper was run with, the paper's row; then the changes against each base."""
    paper = load_paper_table() if paper is None else paper
    lines = ["| Env. | Strategy | " + " | ".join(HEADERS.get(c, c) for c in COLUMNS) + " | runs |",
             "|---|---|" + "---|" * (len(COLUMNS) + 1)]
    for env in table.envs:
        for lab in table.labels[env]:
            cells = table.cells[env][lab]
            out = []
            for column in COLUMNS:
                cell = cells[column]
                text = _fmt_cell(cell, column)
                if cell.best_overall:
                    text = f"***{text}***"
                elif cell.best_in_family:
                    text = f"**{text}**"
                out.append(text)
            lines.append(f"| {env} | {lab} | " + " | ".join(out) + f" | {cells['A_30'].n if cells['A_30'].n else 0} |")
            theirs = paper_rows(paper, env, lab)
            if theirs is not None:
                lines.append(f"| | *paper {PAPER_ENVIRONMENTS[env]}* | "
                             + " | ".join(_paper_text(c, col) for c, col in zip(theirs, COLUMNS)) + " | |")
    lines += ["", "Times in simulated seconds, mean ± std over seeds. **Bold**: best of its strategy family, where the family "
              "has more than one configuration; "
              "***bold italic***: best overall in the environment. —: no run reached it (A_x) or no trigger (T̄).",
              "", _paper_note()]
    if table.failed:
        failed = ", ".join(f"{r.map_id}/{r.label}/seed {r.seed} ({r.run_id})" for r in table.failed)
        lines += ["", f"Failed jobs ({len(table.failed)}): " + failed]
    return "\n".join(lines + ["", *change_markdown(table, paper)]) + "\n"


def change_markdown(table: Table, paper: PaperTable) -> list[str]:
    """Each +S(β) row's change of the mean against its base strategy, ours / the paper's (relative, so that
    buildings of different sizes compare)."""
    title = ["## Change of the mean against the base strategy (ours / paper)", ""]
    lines = ["| Env. | Strategy | vs | " + " | ".join(A_COLUMNS) + " |", "|---|---|---|" + "---|" * len(A_COLUMNS)]
    for env in table.envs:
        for lab in table.labels[env]:
            base = family(lab)
            if lab == base or base not in table.labels[env]:
                continue
            out = []
            for column in A_COLUMNS:
                ours, theirs = table.cells[env][lab][column].mean, table.cells[env][base][column].mean
                change = (ours - theirs) / theirs if ours is not None and theirs else None
                paired = PAPER_ENVIRONMENTS.get(env)
                out.append(f"{_pct(change)} / {_pct(paper_change(paper, paired, lab, column) if paired else None)}")
            lines.append(f"| {env} | {lab} | {base} | " + " | ".join(out) + " |")
    if len(lines) == 2:
        return title + ["No +S(β) configuration ran beside its base strategy."]
    return title + lines + ["", "Negative: sooner than the base strategy. The paper's change is that of the "
                                "environment the building is set against; — where there is none."]


def to_latex(table: Table, paper: PaperTable | None = None) -> str:
    """A booktabs table with the paper's marks: \\textbf per family, \\cellcolor{CornflowerBlue} overall;
    the paper's own row in italics under each configuration it ran."""
    paper = load_paper_table() if paper is None else paper
    cols = " & ".join(["Env.", "Strategy"] + [f"${c.replace('_', '_{')}}}$" if c != "T_bar" else r"$\bar{T}$" for c in COLUMNS])
    lines = [r"% needs \usepackage{booktabs} and \usepackage[table,dvipsnames]{xcolor}",
             r"\begin{tabular}{ll" + "c" * len(COLUMNS) + "}", r"\toprule", cols + r" \\", r"\midrule"]
    for i, env in enumerate(table.envs):
        if i:
            lines.append(r"\midrule")
        for lab in table.labels[env]:
            out = []
            for column in COLUMNS:
                cell = table.cells[env][lab][column]
                text = _tex(_fmt_cell(cell, column))
                if cell.best_in_family or cell.best_overall:
                    text = rf"\textbf{{{text}}}"
                if cell.best_overall:
                    text = r"\cellcolor{CornflowerBlue}" + text
                out.append(text)
            name = lab.replace("*", "$^*$")
            env_tex = env.replace("_", r"\_")
            lines.append(env_tex + r" & \texttt{" + name + "} & " + " & ".join(out) + r" \\")
            theirs = paper_rows(paper, env, lab)
            if theirs is not None:
                texts = [_tex(_paper_text(c, col)) for c, col in zip(theirs, COLUMNS)]
                lines.append(r" & \textit{paper $e_" + PAPER_ENVIRONMENTS[env][1:] + "$} & "
                             + " & ".join(r"\textit{" + t + "}" for t in texts) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines) + "\n"


def _tex(text: str) -> str:
    return text.replace("±", r"$\pm$").replace("—", "--")


def to_html(table: Table, paper: PaperTable | None = None) -> str:
    """An HTML table: bold per family, a blue background for the best overall; the paper's row in italics."""
    paper = load_paper_table() if paper is None else paper
    head = "".join(f"<th>{html.escape(HEADERS.get(c, c))}</th>" for c in COLUMNS)
    body = []
    for env in table.envs:
        for lab in table.labels[env]:
            tds = []
            for column in COLUMNS:
                cell = table.cells[env][lab][column]
                text = html.escape(_fmt_cell(cell, column))
                style = ' style="background:#6495ED"' if cell.best_overall else ""
                if cell.best_in_family or cell.best_overall:
                    text = f"<b>{text}</b>"
                tds.append(f"<td{style}>{text}</td>")
            body.append(f"<tr><td>{html.escape(env)}</td><td>{html.escape(lab)}</td>{''.join(tds)}</tr>")
            theirs = paper_rows(paper, env, lab)
            if theirs is not None:
                tds = "".join(f"<td><i>{html.escape(_paper_text(c, col))}</i></td>" for c, col in zip(theirs, COLUMNS))
                body.append(f'<tr class="paper"><td></td><td><i>paper {PAPER_ENVIRONMENTS[env]}</i></td>{tds}</tr>')
    return ("<table>\n<thead><tr><th>Env.</th><th>Strategy</th>" + head + "</tr></thead>\n<tbody>\n"
            + "\n".join(body) + "\n</tbody>\n</table>\n")


def _evidence_text(c: Comparison) -> str:
    return (f"`{c.env}` {c.label} vs {c.base} on {c.column}: Δ {c.diff:+.1f} s ({_pct(c.relative)}), "
            f"95 % CI [{c.ci_low:+.1f}, {c.ci_high:+.1f}] s, Mann–Whitney p = {c.p_value:.3f}, n = {c.n} vs {c.n_base}")


def finding_line(judged: FindingVerdict, paper: PaperTable) -> str:
    """One verdict line: the claim, the verdict, the cell behind it, the paper's own changes and the verdict
    per building."""
    finding = judged.finding
    head = f"- **{finding.claim}** ({finding.configurations} against {finding.base}, {', '.join(finding.columns)}): "
    evidence = judged.evidence
    if evidence is None:
        return head + (f"**{judged.verdict}**: no runs of {finding.configurations} beside {finding.base} "
                       "with two or more seeds on the same building.")
    c = evidence.comparison
    counts = {v: sum(cell.verdict == v for cell in judged.cells) for v in (REPRODUCES, CONTRADICTS, CANNOT_TELL)}
    theirs = ", ".join(f"{env} {_pct(paper_change(paper, env, c.label, c.column))}"
                       for env in sorted({key[0] for key in paper}))
    per_env = "; ".join(f"`{env}` {verdict}" for env, verdict in judged.by_env.items())
    return (head + f"**{judged.verdict}** — {'closest' if judged.verdict == CANNOT_TELL else 'behind it'}: "
            f"{_evidence_text(c)}; paper's change of {c.label} on {c.column}: {theirs}. Cells: "
            f"{counts[REPRODUCES]} reproduce, {counts[CONTRADICTS]} contradict, {counts[CANNOT_TELL]} cannot tell; "
            f"by building: {per_env}.")


def comparisons_markdown(comparisons: list[Comparison], findings: list[FindingVerdict], paper: PaperTable) -> str:
    """The paper's findings judged on our runs, then every +S(β) against its base strategy."""
    verdict_of = {(cell.comparison.env, cell.comparison.label, cell.comparison.column): cell.verdict
                  for judged in findings for cell in judged.cells}
    lines = ["# The paper's findings on our runs", "",
             *(finding_line(judged, paper) for judged in findings), "",
             f"A cell is one configuration against its base strategy on one building and one A_x. A claim that a "
             f"configuration is faster is reproduced by a cell whose 95 % bootstrap interval of the difference lies "
             f"below 0 with a Mann–Whitney p < {ALPHA:g}, and contradicted by one above 0 with p < {ALPHA:g}; "
             f"\"no gain\" is contradicted by a significant speed-up and reproduced by an interval above "
             f"−{NO_GAIN_MARGIN:.0%} of the base strategy's mean. A finding reproduces (contradicts) when its "
             "deciding cells all reproduce (contradict) it; with none deciding, or cells that disagree, we cannot "
             "tell. Our buildings are not the paper's: the verdicts rest on directions and changes against the base "
             "strategy, and the paper's changes are given beside them.", "",
             "# Every +S(β) against its base strategy", "",
             "| Env. | Config | vs | A_x | Δ mean (s) | Δ (% of base) | 95 % bootstrap CI | Mann–Whitney p | n | "
             "paper Δ | verdict |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in comparisons:
        paired = PAPER_ENVIRONMENTS.get(c.env)
        theirs = _pct(paper_change(paper, paired, c.label, c.column)) if paired else "—"
        lines.append(f"| {c.env} | {c.label} | {c.base} | {c.column} | {c.diff:+.1f} | {_pct(c.relative)} | "
                     f"[{c.ci_low:+.1f}, {c.ci_high:+.1f}] | {c.p_value:.3f} | {c.n} vs {c.n_base} | {theirs} | "
                     f"{verdict_of.get((c.env, c.label, c.column), '')} |")
    lines += ["", "Δ < 0: the +S(β) configuration reaches that coverage sooner than its base strategy. paper Δ: the "
              "paper's change in the environment the building is set against. verdict: for the cells a finding covers."]
    return "\n".join(lines) + "\n"


def _pyplot():
    """matplotlib's pyplot on the file-only Agg backend (reports run without a display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save_with_caption(fig, caption: str, path: Path) -> None:
    """Save ``fig`` with ``caption`` under its panels, wrapped to the figure's width."""
    width, height = fig.get_size_inches()
    lines = textwrap.wrap(caption, width=int(width * 16))
    fig.text(0.5, 0.01, "\n".join(lines), ha="center", va="bottom", fontsize=8)
    fig.tight_layout(rect=(0, (0.14 * len(lines) + 0.06) / height, 1, 1))
    fig.savefig(path, dpi=120)


def progression_plot(table: Table, path: Path) -> Path:
    """Mean coverage against time with a ±1 std band, one line per configuration, one panel per environment."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(table.envs), figsize=(6 * len(table.envs), 4.2), squeeze=False)
    for ax, env in zip(axes[0], table.envs):
        for lab in table.labels[env]:
            group = [r for r in table.runs if r.map_id == env and r.label == lab and r.curve_t.size]
            if not group:
                continue
            horizon = max(r.curve_t[-1] for r in group)
            grid = np.linspace(0, horizon, 400)
            curves = np.array([np.interp(grid, r.curve_t, r.curve_c, right=r.curve_c[-1]) for r in group]) * 100
            mean, std = curves.mean(axis=0), curves.std(axis=0)
            (line,) = ax.plot(grid, mean, label=f"{lab} (n={len(group)})", lw=1.4)
            ax.fill_between(grid, mean - std, mean + std, color=line.get_color(), alpha=0.15)
        ax.set_title(env)
        ax.set_xlabel("time (simulated s)")
        ax.set_ylabel("covered area A (%)")
        ax.set_ylim(0, 101)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _num(value: float | None, spec: str = ".0f") -> str:
    return "—" if value is None else format(value, spec)


def _paper_coverage(saving: TerminationSaving) -> str:
    cover = saving.paper_coverage
    if cover is None:
        return "—"
    if cover.estimate is None:
        return f"≥ {cover.low:.0%} (after A_99)"
    return f"{cover.estimate:.1%} (A_{round(100 * cover.low)}–A_{round(100 * cover.high)})" if cover.low else \
        f"{cover.estimate:.1%} (before A_{round(100 * cover.high)})"


def termination_markdown(timings: list[TerminationTiming], savings: list[TerminationSaving]) -> str:
    """When T̄ fell against A_90 and the end of each run (the learned criterion should fire in between), and
    what stopping there would have left unexplored and saved, beside the paper's figures."""
    lines = ["# T̄ against A_90 and the end of the run", "",
             "| env | configuration | runs | T̄ never | T̄ < A_90 | A_90 ≤ T̄ ≤ end | median T̄ − A_90 (s) |",
             "|---|---|---|---|---|---|---|"]
    for t in timings:
        lag = "—" if t.median_lag_s is None else f"{t.median_lag_s:+.0f}"
        lines.append(f"| {t.env} | {t.label} | {t.runs} | {t.never} | {t.early} | {t.in_window} | {lag} |")
    lines += ["", "# What stopping at T̄ would leave and save", "",
              "| env | configuration | runs with T̄ | coverage at T̄ | unknown at T̄ (m²) | unknown at T̄ (%) | "
              "saved vs end (s) | saved vs end (%) | A_99 − T̄ (s) | paper T̄ (s) | paper coverage at T̄ | "
              "paper A_99 − T̄ (s) | paper A_99 − T̄ (% of A_99) |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in savings:
        unknown = None if s.coverage is None else 1.0 - s.coverage
        paper_share = s.paper_saved_s / s.paper_a99 if s.paper_saved_s is not None and s.paper_a99 else None
        lines.append(f"| {s.env} | {s.label} | {s.runs} | {_num(s.coverage, '.1%')} | {_num(s.unknown_m2, '.1f')} | "
                     f"{_num(unknown, '.1%')} | {_num(s.saved_s)} | {_num(s.saved_share, '.0%')} | "
                     f"{_num(s.before_a99_s, '+.0f')} | {_num(s.paper_t_bar, '.1f')} | {_paper_coverage(s)} | "
                     f"{_num(s.paper_saved_s, '+.0f')} | {_num(paper_share, '+.0%')} |")
    lines += ["", "Means over the runs with a T̄. Coverage and unknown area are shares of the reachable area; "
              "saved: the run's end − T̄. The paper reports neither run ends nor coverage at T̄: its coverage at "
              "T̄ is read off its mean A_x (linear between the two levels around T̄), and A_99 − T̄ stands in for "
              "the time saved (positive: T̄ before A_99). Paper figures are those of the environment the building "
              "is set against; — where there is none."]
    return "\n".join(lines) + "\n"


def saliency_markdown(rows: list[RunRow]) -> str:
    """The saliency structure per environment and configuration: means over runs of ``saliency_stats`` figures."""
    groups: dict[tuple[str, str], list[dict[str, float]]] = {}
    for row in sorted(rows, key=lambda r: (r.map_id, r.label, r.seed)):
        if row.saliency:
            groups.setdefault((row.map_id, row.label), []).append(row.saliency)
    lines = [f"# Saliency structure (decisions below {DEFAULT_BEFORE_COVERAGE:.0%} coverage, mean over runs)", "",
             "| env | configuration | runs | decisions | ≥ 2 areas | all-zero CAM | median area (share of known) | ≥ 2 distinct S |",
             "|---|---|---|---|---|---|---|---|"]
    for (env, label), found in groups.items():
        mean = {key: float(np.mean([f[key] for f in found if key in f])) for key in SUMMARY_KEYS}
        lines.append(f"| {env} | {label} | {len(found)} | {mean['decisions']:.0f} | {mean['multi_area_share']:.0%} | "
                     f"{mean['all_zero_share']:.0%} | {mean['median_area_fraction']:.1%} | {mean['distinct_s_share']:.0%} |")
    if not groups:
        lines.append("| — | no run with a saliency provider | | | | | | |")
    return "\n".join(lines) + "\n"


def beta_sweep_plot(sweeps: dict[tuple[str, str], dict[str, list[BetaPoint]]], path: Path) -> Path:
    """A_50, A_90 and A_99 against β, mean with its 95 % bootstrap interval, one panel per building and strategy."""
    plt = _pyplot()
    envs = sorted({env for env, _ in sweeps})
    strategies = list(dict.fromkeys(strategy for _, strategy in sweeps))
    fig, axes = plt.subplots(len(envs), len(strategies), figsize=(5.5 * len(strategies), 3.8 * len(envs)), squeeze=False)
    for i, env in enumerate(envs):
        for j, strategy in enumerate(strategies):
            ax = axes[i][j]
            if (env, strategy) not in sweeps:
                ax.set_axis_off()
                continue
            for column, points in sweeps[(env, strategy)].items():
                betas = np.array([p.beta for p in points])
                means = np.array([p.mean for p in points])
                low = np.array([p.mean - p.ci_low if p.ci_low is not None else 0.0 for p in points])
                high = np.array([p.ci_high - p.mean if p.ci_high is not None else 0.0 for p in points])
                ax.errorbar(betas, means, yerr=[low, high], marker="o", ms=4, capsize=3, lw=1.2, label=column)
            ax.axvline(0.0, color="grey", lw=0.8, ls=":")
            ax.set_title(f"{env} — {strategy}+S(β)")
            ax.set_xlabel("β")
            ax.set_ylabel("time to reach A_x (simulated s)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    _save_with_caption(fig, "Mean over seeds; bars: 95 % bootstrap interval of the mean (none with a single run). "
                       "β = 0 is the base strategy.", path)
    plt.close(fig)
    return path


PROVIDER_ORDER = ("gradcam", "gradcam_pp", "random")
PAPER_S_RANGE, PAPER_S_MEAN = (0.0, 0.25), 0.15


def saliency_samples(rows: list[RunRow]) -> tuple[dict[str, np.ndarray], dict[str, int], int]:
    """S(f) of every frontier at every decision, per saliency provider, from each run's ``result.json``;
    with the number of runs per provider and of runs skipped because their folder is gone."""
    values: dict[str, list[float]] = {}
    runs: dict[str, int] = {}
    gone = 0
    for row in rows:
        if row.saliency_provider == "none":
            continue
        result = Path(row.run_dir) / RESULT_FILE if row.run_dir else None
        if result is None or not result.exists():
            gone += 1
            continue
        found = json.loads(result.read_text()).get("saliency_values") or []
        values.setdefault(row.saliency_provider, []).extend(float(v) for v in found if v is not None)
        runs[row.saliency_provider] = runs.get(row.saliency_provider, 0) + 1
    order = sorted(values, key=lambda name: (PROVIDER_ORDER.index(name) if name in PROVIDER_ORDER else len(PROVIDER_ORDER), name))
    return {name: np.array(values[name], dtype=float) for name in order}, runs, gone


def s_distribution_plot(samples: dict[str, np.ndarray], runs: dict[str, int], gone: int, path: Path) -> str:
    """A histogram of S(f) per provider beside the paper's range (shaded) and mean (line); returns the caption."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(samples), figsize=(5.5 * len(samples), 4.0), squeeze=False)
    for ax, (name, values) in zip(axes[0], samples.items()):
        ax.axvspan(*PAPER_S_RANGE, color="tab:orange", alpha=0.15, label="paper's range [0, 0.25]")
        ax.axvline(PAPER_S_MEAN, color="tab:orange", lw=1.5, label="paper's mean 0.15")
        if values.size:
            top = max(1.0, float(values.max()))
            ax.hist(values, bins=np.linspace(0.0, top, 51), weights=np.full(values.size, 1.0 / values.size), color="tab:blue")
            nonzero = values[values > 0]
            ax.axvline(values.mean(), color="tab:blue", ls="--", lw=1.2, label=f"our mean {values.mean():.3f}")
            ax.text(0.98, 0.97, f"{values.size} values, {runs[name]} runs\nS = 0: {np.mean(values == 0):.0%}\n"
                    f"mean of S > 0: {nonzero.mean() if nonzero.size else 0.0:.3f}", transform=ax.transAxes,
                    ha="right", va="top", fontsize=8)
        ax.set_title(f"S(f) — {name}")
        ax.set_xlabel("S(f)")
        ax.set_ylabel("share of frontier evaluations")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="center right")
    caption = (f"S(f) of every frontier at every decision, {sum(runs.values())} runs read from their result.json; "
               f"{gone} run(s) skipped: their folder is gone")
    _save_with_caption(fig, caption, path)
    plt.close(fig)
    return caption


def write_report(rows: list[RunRow], out_dir: Path) -> tuple[dict[str, Path], list[str]]:
    """Write every output of the report into ``out_dir``; returns them by kind, and notes on what was left out."""
    table = build_table(rows)
    paper = load_paper_table()
    out_dir.mkdir(parents=True, exist_ok=True)
    comparisons = compare_to_base(table)
    findings = judge_findings(comparisons, paper)
    savings = termination_savings(table, paper)
    notes = []
    files = {
        "markdown": out_dir / "table1.md",
        "latex": out_dir / "table1.tex",
        "html": out_dir / "table1.html",
        "comparisons": out_dir / "comparisons.md",
        "termination": out_dir / "termination.md",
        "saliency": out_dir / "saliency.md",
        "plot": out_dir / "progression.png",
        "data": out_dir / "table1.json",
    }
    files["markdown"].write_text(to_markdown(table, paper))
    files["latex"].write_text(to_latex(table, paper))
    files["html"].write_text(to_html(table, paper))
    files["comparisons"].write_text(comparisons_markdown(comparisons, findings, paper))
    files["termination"].write_text(termination_markdown(termination_timing(table), savings))
    files["saliency"].write_text(saliency_markdown(rows))
    progression_plot(table, files["plot"])
    # A figure these runs cannot draw is removed, so that one of an earlier report does not speak for them.
    sweeps = beta_sweeps(table)
    if sweeps:
        files["beta_sweep"] = beta_sweep_plot(sweeps, out_dir / "beta_sweep.png")
    else:
        (out_dir / "beta_sweep.png").unlink(missing_ok=True)
        notes.append("beta_sweep.png not written: no strategy has runs at more than two β values on one building")
    samples, runs, gone = saliency_samples(table.runs)
    if samples:
        files["s_distribution"] = out_dir / "s_distribution.png"
        notes.append("s_distribution.png: " + s_distribution_plot(samples, runs, gone, files["s_distribution"]))
    else:
        (out_dir / "s_distribution.png").unlink(missing_ok=True)
        notes.append(f"s_distribution.png not written: no run with a saliency provider has its folder ({gone} gone)")
    data = {env: {lab: {c: vars(cell) for c, cell in table.cells[env][lab].items()} for lab in table.labels[env]} for env in table.envs}
    files["data"].write_text(json.dumps({
        "cells": data, "failed": [r.run_id for r in table.failed],
        "comparisons": [{**vars(c), "relative": c.relative} for c in comparisons],
        "paper_environments": PAPER_ENVIRONMENTS,
        "findings": [{"claim": f.finding.claim, "verdict": f.verdict, "by_env": f.by_env,
                      "evidence": vars(f.evidence.comparison) if f.evidence else None,
                      "cells": [{**vars(c.comparison), "verdict": c.verdict, "paper_change": c.paper_change}
                                for c in f.cells]} for f in findings],
        "termination_savings": [{**vars(s), "paper_coverage": vars(s.paper_coverage) if s.paper_coverage else None}
                                for s in savings],
    }, indent=2) + "\n")
    return files, notes


def report_experiment(experiment: str) -> str:
    """The MLflow experiment that holds the report runs of ``experiment``: its own, so that the episode view
    lists episodes only."""
    return f"{experiment}-reports"


def log_report(uri: str, experiment: str, files: dict[str, Path], sweep_id: str | None) -> str:
    """A "report" run holding the report files as artifacts, in the experiment ``report_experiment(experiment)``."""
    client = tracking_client(uri)
    experiment_id = ensure_experiment(uri, report_experiment(experiment))
    name = f"report {Path(sweep_id).name if sweep_id else experiment}"
    run = with_retries(lambda: client.create_run(experiment_id, run_name=name,
                                                 tags={"report": "true", "sweep_id": sweep_id or "", "episodes_experiment": experiment}))
    for path in files.values():
        with_retries(lambda p=path: client.log_artifact(run.info.run_id, str(p), artifact_path="report"))
    with_retries(lambda: client.set_terminated(run.info.run_id))
    return run.info.run_id


def find_sweep_experiment(uri: str, sweep_id: str) -> str:
    """The experiment whose runs carry the sweep tag ``sweep_id``; none or several is a ``ReportError``."""
    client = tracking_client(uri)
    experiments = with_retries(lambda: client.search_experiments())
    holding = [e.name for e in experiments if with_retries(lambda e=e: client.search_runs(
        [e.experiment_id], filter_string=f"tags.sweep_id = '{sweep_id}'", max_results=1))]
    holding = [name for name in holding if not name.endswith("-reports")]
    if len(holding) == 1:
        return holding[0]
    if holding:
        raise ReportError(f"sweep {sweep_id!r} has runs in several experiments ({', '.join(sorted(holding))}); pick one with --experiment")
    names = ", ".join(sorted(e.name for e in experiments)) or "(none)"
    raise ReportError(f"no experiment at {uri} has runs of sweep {sweep_id!r} (the sweep folder as the run command "
                      f"printed it, e.g. multirun/<date>/<time>); experiments there: {names}")


def pair_markdown(comparisons: list[Comparison], label: str, other: str) -> str:
    """``label`` against ``other`` on every map and A_x: difference of means, 95 % bootstrap interval, Mann–Whitney p."""
    lines = [f"# {label} against {other}", "",
             "| Env. | A_x | Δ mean (s) | Δ (% of " + other + ") | 95 % bootstrap CI | Mann–Whitney p | n |",
             "|---|---|---|---|---|---|---|"]
    lines += [f"| {c.env} | {c.column} | {c.diff:+.1f} | {_pct(c.relative)} | [{c.ci_low:+.1f}, {c.ci_high:+.1f}] | "
              f"{c.p_value:.3f} | {c.n} vs {c.n_base} |" for c in comparisons]
    lines += ["", f"Δ < 0: {label} reaches that coverage sooner than {other}. A_x columns reached in fewer than two runs "
              "of either configuration are left out."]
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="explorekit report", description=__doc__)
    parser.add_argument("--experiment", default=None,
                        help="MLflow experiment name (default: the one holding --sweep's runs, else explorekit)")
    parser.add_argument("--sweep", default=None, help="only the runs of this sweep (its folder, the sweep_id tag)")
    parser.add_argument("--uri", default=None, help="tracking URI (default: sqlite:///<cwd>/mlflow.db)")
    parser.add_argument("--out", default="report", help="output folder (default: ./report)")
    parser.add_argument("--compare", nargs=2, metavar=("A", "B"), default=None,
                        help="also compare configuration A with B (labels as in Table I, e.g. NF IG)")
    args = parser.parse_args(argv)
    uri = resolve_tracking_uri(args.uri, Path.cwd())
    if uri.startswith("sqlite:///") and not Path(uri[len("sqlite:///"):]).exists():
        raise ReportError(f"no tracking store at {uri}: run an experiment first, or pass --uri")
    experiment = args.experiment or (find_sweep_experiment(uri, args.sweep) if args.sweep else "explorekit")
    rows = load_runs(uri, experiment, args.sweep)
    files, notes = write_report(rows, Path(args.out))
    if args.compare:
        label, other = args.compare
        files["compare"] = Path(args.out) / f"compare_{_slug(label)}_vs_{_slug(other)}.md"
        files["compare"].write_text(pair_markdown(compare_pair(build_table(rows), label, other), label, other))
    run_id = log_report(uri, experiment, files, args.sweep)
    print(files["markdown"].read_text())
    if args.compare:
        print(files["compare"].read_text())
    for note in notes:
        print(note)
    print(f"report written to {Path(args.out).resolve()} and logged as MLflow run {run_id} "
          f"(experiment {report_experiment(experiment)!r})")


def _slug(label: str) -> str:
    """A file-name form of a configuration label: IG*+S(-2) → IGstar_S-2."""
    return label.replace("*", "star").replace("+S(", "_S").replace(")", "")
