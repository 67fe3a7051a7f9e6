"""``explorekit report``: Table I, the progression plot and the +S(β) statistics from an MLflow
experiment or sweep, written as Markdown, LaTeX (booktabs) and HTML and logged back to MLflow as
the artifacts of a parent "report" run.
"""

from __future__ import annotations

import argparse
import html
import json
from pathlib import Path

import numpy as np

from explorekit.comparison import (
    COLUMNS,
    Comparison,
    ReportError,
    RunRow,
    Table,
    TerminationTiming,
    build_table,
    compare_to_base,
    label_for,
    termination_timing,
)
from explorekit.saliency_stats import DEFAULT_BEFORE_COVERAGE, SUMMARY_KEYS
from explorekit.tracking import _client, _retry, resolve_tracking_uri

HEADERS = {"T_bar": "T̄"}


def load_runs(uri: str, experiment: str, sweep_id: str | None = None) -> list[RunRow]:
    """Every episode run of ``experiment`` (optionally one sweep), with its A_x, T̄ and coverage curve."""
    client = _client(uri)
    found = _retry(lambda: client.get_experiment_by_name(experiment))
    if found is None:
        names = sorted(e.name for e in _retry(lambda: client.search_experiments()))
        raise ReportError(f"no MLflow experiment named {experiment!r} at {uri}; experiments there: {', '.join(names) or '(none)'}")
    runs = [r for r in _retry(lambda: client.search_runs([found.experiment_id], max_results=50000))
            if r.data.tags.get("report") != "true"]
    if sweep_id is not None:
        runs = [r for r in runs if r.data.tags.get("sweep_id") == sweep_id]
        if not runs:
            sweeps = sorted({r.data.tags.get("sweep_id", "") for r in _retry(lambda: client.search_runs([found.experiment_id]))} - {""})
            raise ReportError(f"sweep {sweep_id!r} has no runs in experiment {experiment!r}; sweeps there: {', '.join(sweeps) or '(none)'}")
    rows = []
    for run in runs:
        tags, params, metrics = run.data.tags, run.data.params, run.data.metrics
        label = tags.get("label") or label_for(params.get("strategy.name", "?"), float(params.get("beta", 0) or 0))
        history = _retry(lambda rid=run.info.run_id: client.get_metric_history(rid, "coverage"))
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
        ))
    return rows


def _fmt(cell, digits: int = 1) -> str:
    if cell.mean is None:
        return "—"
    return f"{cell.mean:.{digits}f} ± {cell.std:.{digits}f}" if cell.std is not None else f"{cell.mean:.{digits}f}"


def _fmt_tbar(cell) -> str:
    return "—" if cell.mean is None else f"{cell.mean:.1f}"


def to_markdown(table: Table) -> str:
    """Bold: best per strategy family; bold italic: best overall in the environment (lower is better)."""
    lines = ["| Env. | Strategy | " + " | ".join(HEADERS.get(c, c) for c in COLUMNS) + " | runs |",
             "|---|---|" + "---|" * (len(COLUMNS) + 1)]
    for env in table.envs:
        for lab in table.labels[env]:
            cells = table.cells[env][lab]
            out = []
            for column in COLUMNS:
                cell = cells[column]
                text = _fmt_tbar(cell) if column == "T_bar" else _fmt(cell)
                if cell.best_overall:
                    text = f"***{text}***"
                elif cell.best_in_family:
                    text = f"**{text}**"
                out.append(text)
            lines.append(f"| {env} | {lab} | " + " | ".join(out) + f" | {cells['A_30'].n if cells['A_30'].n else 0} |")
    lines += ["", "Times in simulated seconds, mean ± std over seeds. **Bold**: best per strategy family; "
              "***bold italic***: best overall in the environment. —: no run reached it (A_x) or no trigger (T̄)."]
    if table.failed:
        lines += ["", f"Failed jobs ({len(table.failed)}): " + ", ".join(f"{r.map_id}/{r.label}/seed {r.seed} ({r.run_id})" for r in table.failed)]
    return "\n".join(lines) + "\n"


def to_latex(table: Table) -> str:
    """A booktabs table with the paper's marks: \\textbf per family, \\cellcolor{CornflowerBlue} overall."""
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
                text = (_fmt_tbar(cell) if column == "T_bar" else _fmt(cell)).replace("±", r"$\pm$").replace("—", "--")
                if cell.best_in_family or cell.best_overall:
                    text = rf"\textbf{{{text}}}"
                if cell.best_overall:
                    text = r"\cellcolor{CornflowerBlue}" + text
                out.append(text)
            name = lab.replace("*", "$^*$")
            env_tex = env.replace("_", r"\_")
            lines.append(env_tex + r" & \texttt{" + name + "} & " + " & ".join(out) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines) + "\n"


def to_html(table: Table) -> str:
    """An HTML table: bold per family, a blue background for the best overall."""
    head = "".join(f"<th>{html.escape(HEADERS.get(c, c))}</th>" for c in COLUMNS)
    body = []
    for env in table.envs:
        for lab in table.labels[env]:
            tds = []
            for column in COLUMNS:
                cell = table.cells[env][lab][column]
                text = html.escape(_fmt_tbar(cell) if column == "T_bar" else _fmt(cell))
                style = ' style="background:#6495ED"' if cell.best_overall else ""
                if cell.best_in_family or cell.best_overall:
                    text = f"<b>{text}</b>"
                tds.append(f"<td{style}>{text}</td>")
            body.append(f"<tr><td>{html.escape(env)}</td><td>{html.escape(lab)}</td>{''.join(tds)}</tr>")
    return ("<table>\n<thead><tr><th>Env.</th><th>Strategy</th>" + head + "</tr></thead>\n<tbody>\n"
            + "\n".join(body) + "\n</tbody>\n</table>\n")


def comparisons_markdown(comparisons: list[Comparison]) -> str:
    lines = ["| Env. | Config | vs | A_x | Δ mean (s) | 95 % bootstrap CI | Mann–Whitney p | n |", "|---|---|---|---|---|---|---|---|"]
    for c in comparisons:
        lines.append(f"| {c.env} | {c.label} | {c.base} | {c.column} | {c.diff:+.1f} | [{c.ci_low:+.1f}, {c.ci_high:+.1f}] | "
                     f"{c.p_value:.3f} | {c.n} vs {c.n_base} |")
    lines += ["", "Δ < 0: the +S(β) configuration reaches that coverage sooner than its base strategy."]
    return "\n".join(lines) + "\n"


def progression_plot(table: Table, path: Path) -> Path:
    """Mean coverage against time with a ±1 std band, one line per configuration, one panel per environment."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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


def termination_markdown(timings: list[TerminationTiming]) -> str:
    """When T̄ fell against A_90 and the end of each run (the learned criterion should fire in between)."""
    lines = ["# T̄ against A_90 and the end of the run", "",
             "| env | configuration | runs | T̄ never | T̄ < A_90 | A_90 ≤ T̄ ≤ end | median T̄ − A_90 (s) |",
             "|---|---|---|---|---|---|---|"]
    for t in timings:
        lag = "—" if t.median_lag_s is None else f"{t.median_lag_s:+.0f}"
        lines.append(f"| {t.env} | {t.label} | {t.runs} | {t.never} | {t.early} | {t.in_window} | {lag} |")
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


def write_report(rows: list[RunRow], out_dir: Path) -> dict[str, Path]:
    """Write every output of the report into ``out_dir``; returns them by kind."""
    table = build_table(rows)
    out_dir.mkdir(parents=True, exist_ok=True)
    comparisons = compare_to_base(table)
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
    files["markdown"].write_text(to_markdown(table))
    files["latex"].write_text(to_latex(table))
    files["html"].write_text(to_html(table))
    files["comparisons"].write_text(comparisons_markdown(comparisons))
    files["termination"].write_text(termination_markdown(termination_timing(table)))
    files["saliency"].write_text(saliency_markdown(rows))
    progression_plot(table, files["plot"])
    data = {env: {lab: {c: vars(cell) for c, cell in table.cells[env][lab].items()} for lab in table.labels[env]} for env in table.envs}
    files["data"].write_text(json.dumps({"cells": data, "failed": [r.run_id for r in table.failed],
                                         "comparisons": [vars(c) for c in comparisons]}, indent=2) + "\n")
    return files


def log_report(uri: str, experiment: str, files: dict[str, Path], sweep_id: str | None) -> str:
    """A parent "report" run holding the report files as artifacts."""
    client = _client(uri)
    exp = _retry(lambda: client.get_experiment_by_name(experiment))
    run = _retry(lambda: client.create_run(exp.experiment_id, run_name="report",
                                           tags={"report": "true", "sweep_id": sweep_id or "", "mlflow.runName": "report"}))
    for path in files.values():
        _retry(lambda p=path: client.log_artifact(run.info.run_id, str(p), artifact_path="report"))
    _retry(lambda: client.set_terminated(run.info.run_id))
    return run.info.run_id


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="explorekit report", description=__doc__)
    parser.add_argument("--experiment", default="explorekit", help="MLflow experiment name (default: explorekit)")
    parser.add_argument("--sweep", default=None, help="only the runs of this sweep (its folder, the sweep_id tag)")
    parser.add_argument("--uri", default=None, help="tracking URI (default: sqlite:///<cwd>/mlflow.db)")
    parser.add_argument("--out", default="report", help="output folder (default: ./report)")
    args = parser.parse_args(argv)
    uri = resolve_tracking_uri(args.uri, Path.cwd())
    if uri.startswith("sqlite:///") and not Path(uri[len("sqlite:///"):]).exists():
        raise ReportError(f"no tracking store at {uri}: run an experiment first, or pass --uri")
    rows = load_runs(uri, args.experiment, args.sweep)
    files = write_report(rows, Path(args.out))
    run_id = log_report(uri, args.experiment, files, args.sweep)
    print(files["markdown"].read_text())
    print(f"report written to {Path(args.out).resolve()} and logged as MLflow run {run_id}")
