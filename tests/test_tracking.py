"""MLflow tracking through a real SQLite store, with real Hydra multiruns (basic and joblib launchers)."""

import json
import subprocess
import sys
from pathlib import Path

import mlflow
import pytest
from mlflow.tracking import MlflowClient

from explorekit.experiments.tracking import flatten, resolve_tracking_uri

EXPLOREKIT = str(Path(sys.executable).with_name("explorekit"))


def test_uri_resolution_is_absolute_and_independent_of_the_job_folder(tmp_path):
    assert resolve_tracking_uri(None, tmp_path) == f"sqlite:///{tmp_path.resolve()}/mlflow.db"
    assert resolve_tracking_uri("sqlite:///runs/x.db", tmp_path) == f"sqlite:///{tmp_path.resolve()}/runs/x.db"
    assert resolve_tracking_uri("sqlite:////abs/x.db", tmp_path) == "sqlite:////abs/x.db"
    assert resolve_tracking_uri("http://127.0.0.1:5000", tmp_path) == "http://127.0.0.1:5000"
    assert flatten({"a": {"b": 1, "c": [1, 2]}}) == {"a.b": "1", "a.c": "[1, 2]"}


@pytest.mark.slow
def test_joblib_multirun_logs_every_run_with_its_coverage_curve(tmp_path):
    sweep = tmp_path / "sweep"
    proc = subprocess.run(
        [EXPLOREKIT, "run", "-m", "map=kth_50052752", "strategy=nf,ig", "seed=0", "hydra/launcher=joblib",
         "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={sweep}", "tracking.experiment=sweep_test"],
        capture_output=True, text=True, cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    assert (tmp_path / "mlflow.db").exists()
    mlflow.set_tracking_uri(uri)
    try:
        frame = mlflow.search_runs(experiment_names=["sweep_test"])
    finally:
        mlflow.set_tracking_uri(None)
    assert len(frame) == 2
    assert sorted(frame["params.strategy.name"]) == ["ig", "nf"]
    assert set(frame["tags.sweep_id"]) == {str(sweep)}
    assert sorted(frame["tags.job_num"]) == ["0", "1"]
    client = MlflowClient(tracking_uri=uri)
    for _, row in frame.iterrows():
        job = sweep / row["tags.job_num"]
        result = json.loads((job / "result.json").read_text())
        assert row["metrics.A_50"] == pytest.approx(result["a_x"]["A_50"])
        assert row["metrics.path_length_m"] == pytest.approx(result["path_length_m"])
        history = client.get_metric_history(row["run_id"], "coverage")
        steps = [m.step for m in history]
        assert steps == sorted(steps) and len(steps) > 50
        assert history[-1].value == pytest.approx(result["final_coverage"], abs=1e-6)
        assert steps[-1] == round(result["sim_time_s"])
        artifacts = {a.path for a in client.list_artifacts(row["run_id"])}
        assert {"result.json", "curve.csv", "decisions.jsonl", "final_map.png"} <= artifacts


@pytest.mark.slow
def test_basic_launcher_sweep_and_tracking_none(tmp_path):
    proc = subprocess.run(
        [EXPLOREKIT, "run", "-m", "map=kth_50052754", "seed=0,1", "tracking=none", f"hydra.sweep.dir={tmp_path / 's'}"],
        capture_output=True, text=True, cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert not (tmp_path / "mlflow.db").exists()
    seeds = [json.loads((tmp_path / "s" / str(j) / "result.json").read_text())["seed"] for j in (0, 1)]
    assert seeds == [0, 1]
