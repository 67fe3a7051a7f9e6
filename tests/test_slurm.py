"""Issue 21: sweeps on a real SLURM cluster (``hydra/launcher=slurm``): one job cancelled mid-run is
recorded ``failed`` with the scheduler's state, MLflow shows the runs while they run, the summary and the
exit status count the failure, and the rerun submits only the failed job.

These tests need a cluster (``.ci/start-slurm`` starts a single-node one, with or without accounting);
without one they are skipped, and the skip names the reason.
"""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

from explorekit.experiments.slurm import job_states

pytestmark = pytest.mark.slurm
EXPLOREKIT = str(Path(sys.executable).with_name("explorekit"))
EXPERIMENT = "slurm"
# Two procedural buildings of 100-150 m, each a few seconds of episode: job 1 is cancelled mid-run.
SWEEP = ["map=procedural", "map.seed=3,4", "map.min_side_m=100", "map.max_side_m=150", "termination.time_budget.budget_s=4000",
         "hydra/launcher=slurm", "hydra.launcher.timeout_min=10", "hydra.launcher.poll_s=1", f"tracking.experiment={EXPERIMENT}"]


def cluster_answers() -> str | None:
    """Why no cluster can run the tests here, or None when ``sinfo`` lists a node that takes jobs."""
    if shutil.which("sinfo") is None:
        return "no SLURM cluster: sinfo is not installed (.ci/start-slurm installs and starts a single-node one)"
    proc = subprocess.run(["sinfo", "--noheader", "--format=%T"], capture_output=True, text=True, timeout=30, check=False)
    if proc.returncode != 0:
        return f"no SLURM cluster answers: {proc.stderr.strip()} (.ci/start-slurm starts one)"
    if not any(state.startswith(("idle", "mixed", "allocated")) for state in proc.stdout.split()):
        return f"the SLURM cluster has no node that takes jobs (sinfo: {proc.stdout.split()})"
    return None


def accounting() -> str:
    out = subprocess.run(["scontrol", "show", "config"], capture_output=True, text=True, timeout=30, check=False).stdout
    return "off" if "accounting_storage/none" in out else "on"


def runs(uri: str) -> list:
    client = MlflowClient(tracking_uri=uri)
    found = client.get_experiment_by_name(EXPERIMENT)
    return client.search_runs([found.experiment_id]) if found else []


def wait_for(condition, sweep: subprocess.Popen, what: str):
    deadline = time.time() + 300
    while time.time() < deadline and sweep.poll() is None:
        if found := condition():
            return found
        time.sleep(0.2)
    raise AssertionError(f"{what} did not happen (sweep rc {sweep.poll()})")


def running_with_params(uri: str) -> dict | None:
    """The RUNNING runs by job number once job 1's is among them with its params logged (the run is created
    before its params are written, so a poll can fall between the two)."""
    running = {r.data.tags["job_num"]: r for r in runs(uri) if r.info.status == "RUNNING"}
    job_one = running.get("1")
    return running if job_one is not None and "map.seed" in job_one.data.params else None


def cancel_job_one_mid_run(sweep: subprocess.Popen, uri: str, sweep_dir: Path) -> dict:
    """Wait until job 1's MLflow run is RUNNING (noting what MLflow shows) and its log says it passed 25 %
    coverage, then ``scancel`` it."""
    running = wait_for(lambda: running_with_params(uri), sweep, "job 1 RUNNING in MLflow with its params")
    log = wait_for(lambda: next((p for p in sweep_dir.glob(".submitit/*_1/*_log.out") if "coverage 25%" in p.read_text()), None),
                   sweep, "job 1 passing 25 % coverage")
    victim = log.parent.name
    subprocess.run(["scancel", victim], check=True)
    return {"running": running, "victim": victim}


@pytest.fixture(scope="module")
def cancelled_sweep(tmp_path_factory):
    reason = cluster_answers()
    if reason:
        pytest.skip(reason)
    root = tmp_path_factory.mktemp("slurm")
    uri = f"sqlite:///{root / 'mlflow.db'}"
    env = {**os.environ, "EXPLOREKIT_TORCH_THREADS": "1"}
    sweep = subprocess.Popen([EXPLOREKIT, "run", "-m", *SWEEP, f"hydra.sweep.dir={root / 'sweep'}"], cwd=root, env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        seen = cancel_job_one_mid_run(sweep, uri, root / "sweep")
        out, err = sweep.communicate(timeout=600)
    finally:
        sweep.kill()
    return {"root": root, "uri": uri, "env": env, "rc": sweep.returncode, "out": out, "err": err, **seen}


def test_the_cancelled_job_is_recorded_failed_with_the_schedulers_state(cancelled_sweep):
    sweep = cancelled_sweep["root"] / "sweep"
    assert cancelled_sweep["rc"] == 1, cancelled_sweep["err"][-3000:]
    assert f"sweep {sweep}: 1 done, 0 running, 1 failed, 0 skipped" in cancelled_sweep["out"]
    assert "1 job(s) of the sweep failed" in cancelled_sweep["err"]
    killed = json.loads((sweep / "1" / "result.json").read_text())
    assert killed["status"] == "failed" and killed["scheduler_state"].startswith("CANCELLED")
    assert killed["reason"].startswith("killed by the scheduler (CANCELLED")
    assert killed["job_reason"] == "terminated by the scheduler"  # the job's own SIGTERM record
    assert killed["decisions"] > 0 and (sweep / "1" / "curve.csv").read_text().count("\n") > 2  # its partial curve
    assert f"JOB {cancelled_sweep['victim'].split('_')[0]}" in killed["log_tail"] and "CANCELLED" in killed["log_tail"]
    done = json.loads((sweep / "0" / "result.json").read_text())
    assert done["status"] == "time_budget"
    assert sorted(p.read_text() for p in (sweep / ".progress").iterdir() if not p.name.startswith(".")) == ["done", "failed"]


def test_mlflow_shows_the_runs_while_they_run_and_the_killed_one_as_killed(cancelled_sweep):
    running = cancelled_sweep["running"]["1"]
    assert running.data.params["map.seed"] == "4" and running.data.tags["sweep_id"].endswith("sweep")
    final = {r.data.tags["job_num"]: r for r in runs(cancelled_sweep["uri"])}
    assert set(final) == {"0", "1"}
    assert final["0"].info.status == "FINISHED"
    assert final["1"].info.status == "KILLED" and final["1"].data.tags["scheduler_state"].startswith("CANCELLED")
    assert final["1"].info.run_id == running.info.run_id  # the run opened at the start, not a second one


def test_the_rerun_submits_only_the_failed_job(cancelled_sweep):
    root = cancelled_sweep["root"]
    proc = subprocess.run([EXPLOREKIT, "run", "-m", *SWEEP, f"hydra.sweep.dir={root / 'sweep'}"], cwd=root,
                          env=cancelled_sweep["env"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.count("skipped before submission") == 1 and "submitted 1 job(s)" in proc.stdout
    assert f"sweep {root / 'sweep'}: 1 done, 0 running, 0 failed, 1 skipped" in proc.stdout
    assert json.loads((root / "sweep" / "1" / "result.json").read_text())["status"] == "time_budget"
    statuses = sorted(r.info.status for r in runs(cancelled_sweep["uri"]))
    assert statuses == ["FINISHED", "FINISHED", "KILLED"]


def test_the_scheduler_state_comes_from_sacct_or_squeue(cancelled_sweep):
    """With accounting on, ``sacct`` still knows the killed job; with it off, ``squeue`` does for MinJobAge."""
    victim = cancelled_sweep["victim"]
    state = job_states([victim])[victim]
    assert state.startswith("CANCELLED"), f"accounting {accounting()}: {state}"
    if accounting() == "on":
        # slurmdbd records a job asynchronously; until it has, squeue answers without the "by".
        deadline = time.monotonic() + 60
        while not state.startswith("CANCELLED by ") and time.monotonic() < deadline:
            time.sleep(2)
            state = job_states([victim])[victim]
        assert state.startswith("CANCELLED by "), state  # sacct names who cancelled it
