"""Issue 5: presets, launchers, failed jobs, resume and the report, through real multiruns and MLflow."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from explorekit.comparison import ReportError, RunRow, build_table
from explorekit.report import load_runs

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
    for name in ("table1.md", "table1.tex", "table1.html", "progression.png", "comparisons.md", "termination.md"):
        assert (root / "report" / name).stat().st_size > 100
    assert "NF+S(-2)" in report.stdout and "booktabs" in (root / "report" / "table1.tex").read_text()
    assert "Mann" in (root / "report" / "comparisons.md").read_text()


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
    assert proc.returncode == 0, proc.stderr[-3000:]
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
    from explorekit.comparison import termination_timing

    def row(seed, a90, t_bar, end):
        return RunRow(f"r{seed}", "m", "NF", seed, "frontiers_exhausted", {"A_90": a90, "T_bar": t_bar}, end_s=end)

    rows = [row(0, 100.0, 150.0, 200.0), row(1, 100.0, 80.0, 200.0), row(2, 100.0, None, 200.0), row(3, 100.0, 120.0, 300.0)]
    (timing,) = termination_timing(build_table(rows))
    assert (timing.runs, timing.never, timing.early, timing.in_window) == (4, 1, 1, 2)
    assert timing.median_lag_s == pytest.approx(20.0)


def test_config_key_follows_the_checkpoint_bytes_not_only_its_path(tmp_path):
    from explorekit.jobs import config_key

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

    from explorekit.jobs import CODE_ROOTS, code_digest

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
    from explorekit.comparison import compare_to_base

    values = {0: 0.1, 1: 0.2, 2: 0.3}
    rows = [RunRow(f"{label}{seed}", "m", label, seed, "frontiers_exhausted", {"A_30": v, "A_50": 2 * v + seed})
            for label, seeds in (("NF", (0, 1, 2)), ("NF+S(1)", (2, 1, 0))) for seed in seeds for v in [values[seed]]]
    table = build_table(rows)
    assert table.cells["m"]["NF"]["A_30"].mean == table.cells["m"]["NF+S(1)"]["A_30"].mean
    assert table.cells["m"]["NF"]["A_30"].best_overall and table.cells["m"]["NF+S(1)"]["A_30"].best_overall
    assert compare_to_base(build_table(rows[::-1])) == compare_to_base(table)
