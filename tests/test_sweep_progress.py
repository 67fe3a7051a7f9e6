"""Job states of a sweep, shared on disk between worker processes."""

import pytest

from explorekit.experiments import sweep_progress


def test_counts_follow_each_jobs_latest_state(tmp_path):
    for job in range(4):
        sweep_progress.record(tmp_path, job, "running")
    sweep_progress.record(tmp_path, 0, "done")
    sweep_progress.record(tmp_path, 1, "failed")
    sweep_progress.record(tmp_path, 2, "skipped")
    assert sweep_progress.counts(tmp_path) == {"done": 1, "running": 1, "failed": 1, "skipped": 1}
    assert sweep_progress.progress_line(tmp_path) == f"sweep {tmp_path}: 1 done, 1 running, 1 failed, 1 skipped"


def test_an_empty_sweep_counts_nothing_and_a_bad_state_is_refused(tmp_path):
    assert sweep_progress.counts(tmp_path / "nowhere") == {"done": 0, "running": 0, "failed": 0, "skipped": 0}
    with pytest.raises(ValueError, match="job state 'finished' is not one of done, running, failed, skipped"):
        sweep_progress.record(tmp_path, 0, "finished")
