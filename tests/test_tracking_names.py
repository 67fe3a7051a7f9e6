"""Issue 19, item 2: MLflow runs that tell configurations apart, with the code's commit and the times they
ran; report runs kept out of the episodes' experiment; ``report --sweep`` alone and ``report --compare``.

One real sweep (NF and IG, two seeds, short episodes on a bundled map) into a real SQLite store.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import subprocess

import pytest

from explorekit.cli import main
from explorekit.experiments.comparison import RunRow, build_table
from explorekit.experiments.tracking import tracking_client

DECISIONS = 20


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """The sweep, run in this process through the CLI's Hydra app (no interpreter start per job)."""
    root = tmp_path_factory.mktemp("names")
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(root)
        patch.setenv("EXPLOREKIT_TORCH_THREADS", "1")
        main(["run", "-m", "map=kth_50052754", "strategy=nf,ig", "seed=0,1", f"runner.max_decisions={DECISIONS}",
              "runner.overlay_every=0", "runner.progress=false", "tracking.experiment=names", "hydra.sweep.dir=multirun/names"])
    client = tracking_client(f"sqlite:///{root}/mlflow.db")
    runs = client.search_runs([client.get_experiment_by_name("names").experiment_id])
    return root, client, runs


def report(root, *args):
    """``explorekit report ARGS`` in ``root``: its exit status (0, or 2 for a report error) and its output."""
    with pytest.MonkeyPatch.context() as patch, contextlib.redirect_stdout(io.StringIO()) as out, \
            contextlib.redirect_stderr(io.StringIO()) as err:
        patch.chdir(root)
        try:
            main(["report", *args])
            code = 0
        except SystemExit as stop:
            code = int(stop.code or 0)
    return code, out.getvalue(), err.getvalue()


def test_run_names_and_labels_tell_nf_from_ig(sweep):
    _, _, runs = sweep
    names = sorted(r.info.run_name for r in runs)
    assert names == ["kth_50052754 IG seed0", "kth_50052754 IG seed1", "kth_50052754 NF seed0", "kth_50052754 NF seed1"]
    assert {r.data.params["label"] for r in runs} == {"NF", "IG"}


def test_runs_carry_the_commit_and_the_times_they_ran(sweep):
    root, _, runs = sweep
    head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    for run in runs:
        assert re.fullmatch(f"{head}(-dirty)?", run.data.tags["git_commit"])
        wall = json.loads((root / "multirun" / "names" / run.data.tags["job_num"] / "result.json").read_text())["wall_time_s"]
        lasted = (run.info.end_time - run.info.start_time) / 1000
        assert wall <= lasted < wall + 30, (wall, lasted)


def test_report_by_sweep_alone_keeps_its_run_apart_and_compares_any_two(sweep):
    root, client, _ = sweep
    code, out, _ = report(root, "--sweep", "multirun/names", "--compare", "IG", "NF", "--out", "r")
    assert code == 0 and "(experiment 'names-reports')" in out
    episodes = client.search_runs([client.get_experiment_by_name("names").experiment_id])
    assert len(episodes) == 4 and all(r.data.tags.get("report") != "true" for r in episodes)
    reports = client.search_runs([client.get_experiment_by_name("names-reports").experiment_id])
    assert [r.info.run_name for r in reports] == ["report names"]
    compared = (root / "r" / "compare_IG_vs_NF.md").read_text()
    assert compared.startswith("# IG against NF")
    rows = [line for line in compared.splitlines() if line.startswith("| kth_50052754 | A_")]
    assert rows and all(re.search(r"\| \[[-+]\d+\.\d, [-+]\d+\.\d\] \| \d\.\d{3} \| 2 vs 2 \|$", row) for row in rows)
    code, _, err = report(root, "--sweep", "multirun/names", "--compare", "IG", "NF+S(-2)", "--out", "r2")
    assert code == 2 and "no runs labelled 'NF+S(-2)'; configurations: NF, IG" in err
    code, _, err = report(root, "--sweep", "multirun/elsewhere")
    assert code == 2 and "no experiment at" in err and "sweep 'multirun/elsewhere'" in err


def test_bold_marks_only_families_with_more_than_one_configuration():
    rows = [RunRow(f"{lab}{seed}", "kth_1", lab, seed, "frontiers_exhausted", {"A_30": value + seed})
            for lab, value in (("NF", 100.0), ("IG", 120.0), ("IG+S(2)", 110.0)) for seed in (0, 1)]
    cells = build_table(rows).cells["kth_1"]
    assert not cells["NF"]["A_30"].best_in_family and cells["NF"]["A_30"].best_overall
    assert cells["IG+S(2)"]["A_30"].best_in_family and not cells["IG"]["A_30"].best_in_family
