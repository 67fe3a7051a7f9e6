"""Issue 5: presets, launchers, failed jobs, resume and the report, through real multiruns and MLflow."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from explorekit.experiments.comparison import ReportError, RunRow, build_table
from explorekit.experiments.report import load_runs

EXPLOREKIT = str(Path(sys.executable).with_name("explorekit"))


def cli(cwd, *args, check=True):
    proc = subprocess.run([EXPLOREKIT, *args], capture_output=True, text=True, cwd=cwd)
    if check:
        assert proc.returncode == 0, proc.stderr[-4000:]
    return proc


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """`explorekit run -m +experiment=smoke` (joblib launcher), then `explorekit report`."""
    root = tmp_path_factory.mktemp("smoke")
    run = cli(root, "run", "-m", "+experiment=smoke", f"hydra.sweep.dir={root / 'sweep'}")
    report = cli(root, "report", "--experiment", "smoke", "--out", str(root / "report"))
    assert f"sweep {root / 'sweep'}: 4 done, 0 running, 0 failed, 0 skipped" in run.stdout
    assert run.stdout.count("] started; sweep") == 4 and run.stdout.count("] done; sweep") == 4
    quarters = re.findall(r"\[job \d\] kth_50052754 NF\S* seed \d: coverage \d+% at sim \d+ s", run.stdout)
    assert len(quarters) >= 12  # each job reports its coverage as it passes 25, 50 and 75 %
    return root, report


@pytest.mark.slow
def test_smoke_sweep_report_matches_the_runs_own_results(smoke):
    root, report = smoke
    results = [json.loads(p.read_text()) for p in sorted((root / "sweep").glob("*/result.json"))]
    assert len(results) == 4 and {r["status"] for r in results} == {"frontiers_exhausted"}
    table = json.loads((root / "report" / "table1.json").read_text())["cells"]["kth_50052754"]
    for label, beta in (("NF", 0.0), ("NF+S(-2)", -2.0)):
        runs = [r for r in results if r["config"]["beta"] == beta]
        for column in ("A_30", "A_50", "A_99"):
            values = [r["a_x"][column] for r in runs]
            assert table[label][column]["mean"] == pytest.approx(sum(values) / len(values))
            assert table[label][column]["n"] == 2
    for name in ("table1.md", "table1.tex", "table1.html", "progression.png", "comparisons.md", "termination.md",
                 "s_distribution.png"):
        assert (root / "report" / name).stat().st_size > 100
    assert "NF+S(-2)" in report.stdout and "booktabs" in (root / "report" / "table1.tex").read_text()
    assert "Mann" in (root / "report" / "comparisons.md").read_text()
    # Two β values of NF (0 and −2) are no sweep; kth_50052754 has no paper environment.
    assert not (root / "report" / "beta_sweep.png").exists() and "beta_sweep.png not written" in report.stdout
    assert "| | *paper e" not in (root / "report" / "table1.md").read_text()


@pytest.mark.slow
def test_rerunning_a_sweep_skips_complete_jobs(smoke):
    root, _ = smoke
    again = cli(root, "run", "-m", "+experiment=smoke", f"hydra.sweep.dir={root / 'again'}")
    assert again.stdout.count("skipped: a complete result exists") == 4
    assert f"sweep {root / 'again'}: 0 done, 0 running, 0 failed, 4 skipped" in again.stdout
    rows = load_runs(f"sqlite:///{root}/mlflow.db", "smoke")
    assert len(rows) == 4  # no duplicates; the report run is not an episode


@pytest.mark.slow
def test_a_crashing_job_is_recorded_failed_and_the_sweep_goes_on(tmp_path):
    proc = cli(tmp_path, "run", "-m", "map=kth_50052754", "strategy.alpha=0.0,7.0", "hydra/launcher=joblib",
               f"hydra.sweep.dir={tmp_path / 's'}", "tracking.experiment=crash", check=False)
    assert proc.returncode == 1 and "1 job(s) of the sweep failed" in proc.stderr, proc.stderr[-3000:]
    statuses = {}
    for path in (tmp_path / "s").glob("*/result.json"):
        summary = json.loads(path.read_text())
        statuses[summary["config"]["strategy"]["alpha"]] = summary
    assert statuses[0.0]["status"] == "frontiers_exhausted"
    assert statuses[7.0]["status"] == "failed"
    assert "strategy.alpha=7.0 is outside the allowed range" in statuses[7.0]["reason"]
    assert "Traceback" in statuses[7.0]["error"]
    assert f"sweep {tmp_path / 's'}: 1 done, 0 running, 1 failed, 0 skipped" in proc.stdout
    report = cli(tmp_path, "report", "--experiment", "crash", "--out", str(tmp_path / "r"))
    assert "Failed jobs (1)" in report.stdout


@pytest.mark.slow
def test_submitit_local_launcher_runs_a_two_job_sweep(tmp_path):
    cli(tmp_path, "run", "-m", "map=kth_50052752", "seed=0,1", "hydra/launcher=submitit_local", "tracking=none",
        "hydra.launcher.timeout_min=10", f"hydra.sweep.dir={tmp_path / 's'}")
    seeds = sorted(json.loads(p.read_text())["seed"] for p in (tmp_path / "s").glob("*/result.json"))
    assert seeds == [0, 1]


def test_report_refuses_missing_experiments_empty_sweeps_and_mixed_maps(tmp_path, smoke):
    root, _ = smoke
    proc = cli(root, "report", "--experiment", "nope", check=False)
    assert proc.returncode == 2 and "no MLflow experiment named 'nope'" in proc.stderr and "smoke" in proc.stderr
    proc = cli(root, "report", "--experiment", "smoke", "--sweep", "multirun/none", check=False)
    assert proc.returncode == 2 and "sweep 'multirun/none' has no runs" in proc.stderr
    proc = cli(tmp_path, "report", check=False)
    assert proc.returncode == 2 and "no tracking store" in proc.stderr
    with pytest.raises(ReportError, match="no runs to report"):
        build_table([])
    mixed = [RunRow("a", "kth_1", "NF", 0, "frontiers_exhausted", {"A_30": 1.0}),
             RunRow("b", "kth_2", "NF+S(-2)", 0, "frontiers_exhausted", {"A_30": 2.0})]
    with pytest.raises(ReportError, match="mixes maps across configurations"):
        build_table(mixed)


def test_termination_timing_places_t_bar_against_a90_and_the_end():
    from explorekit.experiments.comparison import termination_timing

    def row(seed, a90, t_bar, end):
        return RunRow(f"r{seed}", "m", "NF", seed, "frontiers_exhausted", {"A_90": a90, "T_bar": t_bar}, end_s=end)

    rows = [row(0, 100.0, 150.0, 200.0), row(1, 100.0, 80.0, 200.0), row(2, 100.0, None, 200.0), row(3, 100.0, 120.0, 300.0)]
    (timing,) = termination_timing(build_table(rows))
    assert (timing.runs, timing.never, timing.early, timing.in_window) == (4, 1, 1, 2)
    assert timing.median_lag_s == pytest.approx(20.0)


def test_config_key_follows_the_checkpoint_bytes_not_only_its_path(tmp_path):
    from explorekit.experiments.jobs import config_key

    checkpoint = tmp_path / "c.pt"
    checkpoint.write_bytes(b"first weights")
    raw = {"seed": 0, "saliency": {"name": "gradcam", "checkpoint": str(checkpoint)}, "output_dir": "a"}
    before = config_key(raw)
    assert config_key({**raw, "output_dir": "b"}) == before
    checkpoint.write_bytes(b"retrained weights, same path")
    assert config_key(raw) != before
    assert config_key({"seed": 0, "saliency": {"name": "none"}}) != config_key({"seed": 1, "saliency": {"name": "none"}})


def test_config_key_follows_the_engine_code(tmp_path):
    import shutil

    from explorekit.experiments.jobs import CODE_ROOTS, code_digest

    copy = tmp_path / "explorekit"
    shutil.copytree(CODE_ROOTS[0], copy, ignore=shutil.ignore_patterns("__pycache__", "data"))
    before = code_digest((copy, tmp_path / "no_plugins_here"))
    assert before == code_digest((copy,))
    runner = copy / "runner.py"
    runner.write_text(runner.read_text() + "\n# a change to the engine\n")
    code_digest.cache_clear()  # a process hashes the code once, as the code it runs does not change
    assert code_digest((copy,)) != before
    assert code_digest(CODE_ROOTS) != code_digest((CODE_ROOTS[0],))


def test_labels_with_a_suffix_after_the_beta_are_ordered_and_tabulated():
    rows = [RunRow(f"r{k}", "m", label, k, "frontiers_exhausted", {"A_30": 10.0 + k})
            for k, label in enumerate(["NF+S(-2) reuse>0.05", "NF+S(-2) reuse>0.0", "NF"])]
    table = build_table(rows)
    assert table.labels["m"] == ["NF", "NF+S(-2) reuse>0.0", "NF+S(-2) reuse>0.05"]


def test_the_table_does_not_depend_on_the_order_runs_were_found_in():
    """Equal results must tie exactly: in arrival order, (0.1 + 0.2) + 0.3 and (0.3 + 0.2) + 0.1 differ."""
    from explorekit.experiments.comparison import compare_to_base

    values = {0: 0.1, 1: 0.2, 2: 0.3}
    rows = [RunRow(f"{label}{seed}", "m", label, seed, "frontiers_exhausted", {"A_30": v, "A_50": 2 * v + seed})
            for label, seeds in (("NF", (0, 1, 2)), ("NF+S(1)", (2, 1, 0))) for seed in seeds for v in [values[seed]]]
    table = build_table(rows)
    assert table.cells["m"]["NF"]["A_30"].mean == table.cells["m"]["NF+S(1)"]["A_30"].mean
    assert table.cells["m"]["NF"]["A_30"].best_overall and table.cells["m"]["NF+S(1)"]["A_30"].best_overall
    assert compare_to_base(build_table(rows[::-1])) == compare_to_base(table)


@pytest.fixture(scope="module")
def beta_sweep(tmp_path_factory):
    """`+experiment=beta_sweep` cut down: NF at β = −2, 0, 1, two seeds, on kth_50052752 (set against the paper's
    e3), random saliency without a network and the cnn criterion every 25 decisions at a low threshold."""
    root = tmp_path_factory.mktemp("beta_sweep")
    cli(root, "run", "-m", "+experiment=beta_sweep", "map=kth_50052752", "strategy=nf", "beta=-2,0,1", "seed=0,1",
        "saliency=random", "saliency.statistics=relu_field", "termination.cnn.every_k=25",
        "termination.cnn.threshold=0.1", "runner.overlay_every=0", f"hydra.sweep.dir={root / 'sweep'}")
    report = cli(root, "report", "--experiment", "beta_sweep", "--out", str(root / "report"))
    results = {(r["config"]["beta"], r["seed"]): r for r in
               (json.loads(p.read_text()) for p in sorted((root / "sweep").glob("*/result.json")))}
    assert len(results) == 6
    return root, report, results


@pytest.mark.slow
def test_table1_sets_the_papers_cell_under_ours_in_every_format(beta_sweep):
    root, _, results = beta_sweep
    lines = (root / "report" / "table1.md").read_text().splitlines()
    ours = next(i for i, line in enumerate(lines) if line.startswith("| kth_50052752 | NF+S(-2) |"))
    a99 = [results[(-2.0, seed)]["a_x"]["A_99"] for seed in (0, 1)]
    assert f"{sum(a99) / 2:.1f} ± " in lines[ours].split(" | ")[7]
    assert lines[ours + 1] == ("| | *paper e3* | 246.8 ± 76.9 | 415.4 ± 94.8 | 749.0 ± 107.9 | 1091.6 ± 202.7 | "
                               "1273.0 ± 55.6 | 2592.6 ± 1177.4 | 1214.0 | |")
    nf = next(i for i, line in enumerate(lines) if line.startswith("| kth_50052752 | NF |"))
    assert lines[nf + 1].endswith("| 1853.2 ± 311.9 | — | |")  # the paper prints no T̄ for NF
    change = next(line for line in lines if line.startswith("| kth_50052752 | NF+S(-2) | NF |"))
    assert change.endswith(" / +40 % |")  # the paper's A_99 on e3: 2592.6 against NF's 1853.2
    assert r"\textit{2592.6 $\pm$ 1177.4}" in (root / "report" / "table1.tex").read_text()
    assert "<td><i>2592.6 ± 1177.4</i></td>" in (root / "report" / "table1.html").read_text()


@pytest.mark.slow
def test_comparisons_give_a_verdict_with_its_interval_for_each_paper_finding(beta_sweep):
    from explorekit.experiments.comparison import FINDINGS

    root, _, results = beta_sweep
    text = (root / "report" / "comparisons.md").read_text()
    verdicts = [line for line in text.splitlines() if line.startswith("- **")]
    assert [line.split("**")[1] for line in verdicts] == [f.claim for f in FINDINGS]
    for line in verdicts:
        assert re.search(r"\*\*(reproduces|contradicts|cannot tell)\*\*", line), line
    a99 = {beta: [results[(beta, seed)]["a_x"]["A_99"] for seed in (0, 1)] for beta in (-2.0, 0.0)}
    diff = sum(a99[-2.0]) / 2 - sum(a99[0.0]) / 2
    assert f"`kth_50052752` NF+S(-2) vs NF on A_99: Δ {diff:+.1f} s" in verdicts[0]
    assert re.search(r"95 % CI \[[-+][0-9.]+, [-+][0-9.]+\] s, Mann–Whitney p = [0-9.]+, n = 2 vs 2", verdicts[0])
    assert "e1 -18 %, e2 -21 %, e3 +40 %" in verdicts[0]  # the paper's own A_99 changes
    assert "NF+S(1) vs NF on A_" in verdicts[1]
    assert verdicts[2].endswith("**cannot tell**: no runs of IG+S(β), β > 0 beside IG with two or more seeds on the same building.")


@pytest.mark.slow
def test_termination_gives_coverage_unknown_area_and_time_saved_at_t_bar(beta_sweep):
    root, _, results = beta_sweep
    text = (root / "report" / "termination.md").read_text()
    savings = text.split("# What stopping at T̄ would leave and save")[1].splitlines()
    assert ("| env | configuration | runs with T̄ | coverage at T̄ | unknown at T̄ (m²) | unknown at T̄ (%) | "
            "saved vs end (s) | saved vs end (%) | A_99 − T̄ (s) | paper T̄ (s) | paper coverage at T̄ |") in text
    for beta, label in ((-2.0, "NF+S(-2)"), (0.0, "NF"), (1.0, "NF+S(1)")):
        row = next(line for line in savings if line.startswith(f"| kth_50052752 | {label} | "))
        cells = row.split(" | ")
        with_t_bar = [results[(beta, seed)] for seed in (0, 1) if results[(beta, seed)]["t_bar"] is not None]
        assert cells[2] == str(len(with_t_bar))
        if with_t_bar:
            saved = sum(r["sim_time_s"] - r["t_bar"] for r in with_t_bar) / len(with_t_bar)
            assert float(cells[6]) == pytest.approx(saved, abs=0.51)
    paper = next(line for line in savings if line.startswith("| kth_50052752 | NF+S(-2) | "))
    assert paper.endswith("| 1214.0 | 93.4% (A_90–A_95) | +1379 | +53% |")


@pytest.mark.slow
def test_runs_carry_their_reachable_area_folder_and_saliency_provider(beta_sweep):
    root, _, results = beta_sweep
    rows = load_runs(f"sqlite:///{root}/mlflow.db", "beta_sweep")
    assert len(rows) == 6 and {r.saliency_provider for r in rows} == {"random"}
    for row in rows:
        result = json.loads((Path(row.run_dir) / "result.json").read_text())
        assert row.reachable_m2 == pytest.approx(result["reachable_m2"]) and row.reachable_m2 > 100
        assert (row.label, row.seed) == ({-2.0: "NF+S(-2)", 0.0: "NF", 1.0: "NF+S(1)"}[result["config"]["beta"]], result["seed"])


@pytest.mark.slow
def test_the_beta_sweep_and_s_distribution_figures_are_written(beta_sweep):
    root, report, results = beta_sweep
    for name in ("beta_sweep.png", "s_distribution.png"):
        assert (root / "report" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert all(r["saliency_values"] for r in results.values() if r["config"]["beta"] != 0.0)
    assert "s_distribution.png: S(f) of every frontier at every decision, 6 runs read from their result.json; " \
           "0 run(s) skipped: their folder is gone" in report.stdout
    data = json.loads((root / "report" / "table1.json").read_text())
    first = data["findings"][0]
    assert first["claim"] == "NF+S(−2) shortens A_99" and [c["column"] for c in first["cells"]] == ["A_99"]
    assert first["cells"][0]["paper_change"] == pytest.approx((2592.6 - 1853.17) / 1853.17)
    gone = root / "sweep" / "0"
    gone.rename(root / "moved")
    try:
        again = cli(root, "report", "--experiment", "beta_sweep", "--out", str(root / "again"))
    finally:
        (root / "moved").rename(gone)
    assert "5 runs read from their result.json; 1 run(s) skipped: their folder is gone" in again.stdout
    assert (root / "again" / "s_distribution.png").exists()
