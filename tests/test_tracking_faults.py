"""Issue 6: a real `mlflow server` on loopback dies in the middle of a sweep; nothing is lost, and
`explorekit sync` uploads what is missing, exactly once however often it runs."""

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

BIN = Path(sys.executable).parent
EXPLOREKIT = str(BIN / "explorekit")


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def start_server(db: Path, port: int, artifacts: Path) -> subprocess.Popen:
    server = subprocess.Popen(
        [str(BIN / "mlflow"), "server", "--backend-store-uri", f"sqlite:///{db}", "--host", "127.0.0.1",
         "--port", str(port), "--artifacts-destination", str(artifacts), "--workers", "1"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )
    deadline = time.time() + 90
    while time.time() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1):
                return server
        except OSError:
            time.sleep(0.5)
    server.kill()
    raise RuntimeError("mlflow server did not start within 90 s")


def stop_server(server: subprocess.Popen) -> None:
    os.killpg(server.pid, 9)
    server.wait(timeout=30)


def episode_runs(uri: str, experiment: str) -> list:
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(experiment)
    return client.search_runs([exp.experiment_id], max_results=1000) if exp else []


@pytest.mark.slow
def test_server_killed_mid_sweep_loses_nothing_and_sync_uploads_each_run_once(tmp_path):
    port = free_port()
    uri = f"http://127.0.0.1:{port}"
    db, artifacts = tmp_path / "server.db", tmp_path / "artifacts"
    server = start_server(db, port, artifacts)
    env = {**os.environ, "MLFLOW_HTTP_REQUEST_MAX_RETRIES": "0", "MLFLOW_HTTP_REQUEST_TIMEOUT": "5"}
    sweep = tmp_path / "sweep"
    proc = subprocess.Popen(
        [EXPLOREKIT, "run", "-m", "map=kth_50052752", "seed=0,1,2,3", f"tracking.uri={uri}", "tracking.experiment=outage",
         f"hydra.sweep.dir={sweep}", "termination.time_budget.budget_s=400"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        deadline = time.time() + 300
        while time.time() < deadline and not episode_runs(uri, "outage"):
            time.sleep(0.5)
        assert episode_runs(uri, "outage"), "no run reached the server"
    finally:
        stop_server(server)
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err[-3000:]
    results = [json.loads(p.read_text()) for p in sorted(sweep.glob("*/result.json"))]
    assert len(results) == 4 and all(r["status"] == "time_budget" for r in results)
    assert "explorekit sync" in err  # the jobs that could not log said how to recover

    server = start_server(db, port, artifacts)
    try:
        before = len([r for r in episode_runs(uri, "outage") if r.info.status == "FINISHED"])
        assert before < 4  # the outage kept some runs off the server (an upload cut off midway is incomplete)
        first = subprocess.run([EXPLOREKIT, "sync", str(sweep), "--uri", uri], cwd=tmp_path, env=env,
                               capture_output=True, text=True)
        assert first.returncode == 0, first.stderr[-2000:]
        assert f"synced {4 - before} run(s)" in first.stdout
        second = subprocess.run([EXPLOREKIT, "sync", str(sweep), "--uri", uri], cwd=tmp_path, env=env,
                                capture_output=True, text=True)
        assert "synced 0 run(s)" in second.stdout and "4 already there" in second.stdout
        runs = episode_runs(uri, "outage")
        assert sorted(int(r.data.params["seed"]) for r in runs) == [0, 1, 2, 3]
        assert len({r.data.tags["run_dir"] for r in runs}) == 4 and all(r.info.status == "FINISHED" for r in runs)
    finally:
        stop_server(server)
