"""Issue 21 without a cluster: a run shows in MLflow while it runs, SIGTERM ends a job ``failed`` with its
partial curve, a sweep with a failed job exits 1, and how the SLURM sweep reads the scheduler's answers."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
from mlflow.tracking import MlflowClient

from explorekit.experiments import slurm, sweep_progress
from explorekit.experiments.slurm_sweep import Watch, WatchLimits, _ending

EXPLOREKIT = str(Path(sys.executable).with_name("explorekit"))


@pytest.mark.slow
def test_sigterm_ends_the_job_failed_with_its_partial_curve_and_the_run_shows_while_it_runs(tmp_path):
    sweep = tmp_path / "s"
    proc = subprocess.Popen(
        [EXPLOREKIT, "run", "-m", "map=procedural", "map.seed=4", "map.min_side_m=100", "map.max_side_m=150",
         "tracking.experiment=sigterm", f"hydra.sweep.dir={sweep}"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, "EXPLOREKIT_TORCH_THREADS": "1"},
    )
    try:
        for line in proc.stdout:
            if "coverage 25%" in line:
                break
        client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path}/mlflow.db")
        (running,) = client.search_runs([client.get_experiment_by_name("sigterm").experiment_id])
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=300)
    finally:
        proc.kill()
    assert running.info.status == "RUNNING" and running.data.params["map.seed"] == "4"
    assert running.data.tags["job_num"] == "0" and running.data.tags["run_dir"] == str((sweep / "0").resolve())
    assert proc.returncode == 1 and "1 job(s) of the sweep failed" in err
    assert f"sweep {sweep}: 0 done, 0 running, 1 failed, 0 skipped" in out
    result = json.loads((sweep / "0" / "result.json").read_text())
    assert result["status"] == "failed" and result["reason"] == "terminated by the scheduler"
    assert result["final_coverage"] >= 0.25 and result["decisions"] > 0
    assert (sweep / "0" / "curve.csv").read_text().count("\n") > 10
    (ended,) = client.search_runs([running.info.experiment_id])
    assert ended.info.run_id == running.info.run_id and ended.info.status == "KILLED"  # as the sweep marks a killed job
    assert ended.data.metrics["final_coverage"] == pytest.approx(result["final_coverage"])


def test_scheduler_answers_are_read_per_array_task():
    states = slurm._parse("11_0|RUNNING\n11_1|CANCELLED by 0\n11_[2-4,7%2]|PENDING\n12|OUT_OF_MEMORY\n")
    assert states == {"11_0": "RUNNING", "11_1": "CANCELLED by 0", "11_2": "PENDING", "11_3": "PENDING", "11_4": "PENDING",
                      "11_7": "PENDING", "12": "OUT_OF_MEMORY"}
    assert slurm.base_state("CANCELLED by 0") == "CANCELLED" and slurm.is_active("COMPLETING")
    assert not slurm.is_active("TIMEOUT") and not slurm.is_active(slurm.GONE)


def watch_of(tmp_path: Path, num: int = 0) -> Watch:
    plan = SimpleNamespace(num=num, context=SimpleNamespace(sweep_dir=tmp_path))
    cancelled: list[bool] = []
    job = SimpleNamespace(job_id=f"5_{num}", paths=SimpleNamespace(result_pickle=tmp_path / f"{num}_result.pkl"),
                          cancelled=cancelled, cancel=lambda check: cancelled.append(check))
    return Watch(plan, job)  # type: ignore[arg-type]


def test_a_job_the_scheduler_no_longer_lists_is_lost_once_its_heartbeat_stops(tmp_path):
    limits = WatchLimits(time_limit_s=600, margin_s=60, poll_s=1)
    watch = watch_of(tmp_path)
    with sweep_progress.heartbeat(tmp_path, 0, every_s=0.05):
        beat = sweep_progress.last_beat(tmp_path, 0)
        assert beat is not None and _ending(watch, slurm.GONE, beat + 1, limits) is None  # it still beats
    stale = beat + sweep_progress.HEARTBEAT_STALE_S + 1
    assert _ending(watch, slurm.GONE, stale, limits) is None  # the margin starts
    lost = _ending(watch, slurm.GONE, stale + 61, limits)
    assert lost.state == "LOST" and "no longer lists the job" in lost.reason
    (tmp_path / "0_result.pkl").write_bytes(b"")
    assert _ending(watch_of(tmp_path), slurm.GONE, stale + 61, limits).reason is None  # it left its result


def test_killed_states_name_the_scheduler_and_a_job_past_its_limit_is_lost(tmp_path):
    limits = WatchLimits(time_limit_s=60, margin_s=30, poll_s=1)
    assert _ending(watch_of(tmp_path), "TIMEOUT", 0, limits).reason == "killed by the scheduler (TIMEOUT)"
    assert _ending(watch_of(tmp_path), "OUT_OF_MEMORY", 0, limits).reason == "killed by the scheduler (OUT_OF_MEMORY)"
    watch = watch_of(tmp_path, 1)
    assert _ending(watch, "RUNNING", 1000.0, limits) is None
    assert _ending(watch, "PENDING", 1050.0, limits) is None and watch.running_since is None  # requeued: its clock restarts
    assert _ending(watch, "RUNNING", 1100.0, limits) is None and _ending(watch, "RUNNING", 1189.0, limits) is None
    lost = _ending(watch, "RUNNING", 1191.0, limits)
    assert lost.state == "LOST" and "past its time limit of 1 min and a margin of 0.5 min" in lost.reason
    assert watch.job.cancelled == [False]  # cancelled, so that it cannot write a record later


@pytest.mark.parametrize(("options", "message"), [({"poll_s": 0}, "hydra.launcher.poll_s=0 must be a positive number"),
                                                  ({"lost_margin_min": -1}, "hydra.launcher.lost_margin_min=-1 must be"),
                                                  ({"timeout_min": "ten"}, "hydra.launcher.timeout_min='ten' must be")])
def test_the_launcher_refuses_limits_that_are_not_positive(options, message):
    from hydra_plugins.explorekit_slurm.launcher import SlurmSweepLauncher

    with pytest.raises(ValueError, match=message):
        SlurmSweepLauncher(**{"timeout_min": 10, **options})
