"""One job of ``explorekit run``: resume check, the episode, result files and tracking.

In a sweep, a job never takes the sweep down: bad input or a crash is recorded as a ``failed``
result with its traceback (on disk and in MLflow) and the other jobs go on. A job whose config
already has a complete result in the tracking store (or in its folder) is skipped, so rerunning an
interrupted sweep only runs what is missing. A SIGTERM (the scheduler ending the job) ends the episode
``failed`` with the reason ``terminated by the scheduler``, its partial curve written, and the job returns.
"""

from __future__ import annotations

import functools
import hashlib
import json
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from explorekit.experiments import sweep_progress
from explorekit.experiments.heap import release_free_heap
from explorekit.experiments.job_signals import sigterm_ends_the_job
from explorekit.results import RESULT_FILE, RunResult, failed_result, format_table, write_result

IGNORED_FOR_KEY = ("output_dir", "tracking", "runner")
CODE_ROOTS = (Path(__file__).resolve().parents[1], Path(__file__).resolve().parents[2] / "plugins")


class JobFailed(RuntimeError):
    """A single run (not a sweep job) ended ``failed``; ``result`` holds it, written to its folder."""

    def __init__(self, result: RunResult) -> None:
        super().__init__(result.reason)
        self.result = result


@dataclass(frozen=True)
class JobContext:
    """Where a job runs and how it is labelled: the launcher's facts, passed in by the CLI."""

    output_dir: Path
    launch_dir: Path
    multirun: bool
    job_num: int
    sweep_id: str
    overrides: tuple[str, ...]

    @property
    def sweep_dir(self) -> Path:
        """The sweep's folder (absolute), where the job-state files live."""
        path = Path(self.sweep_id)
        return path if path.is_absolute() else self.launch_dir / path


@dataclass(frozen=True)
class Tracking:
    """Where a job's run is logged: the resolved URI (None without tracking), the experiment and the run's tags."""

    uri: str | None
    experiment: str
    tags: dict[str, str]


def job_config(cfg: DictConfig) -> tuple[dict[str, Any], str]:
    """A job's resolved config as plain data, and its ``config_key``."""
    raw = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(raw, dict)
    return raw, config_key(raw)


def job_tracking(raw: dict[str, Any], key: str, job: JobContext) -> Tracking:
    """The tracking of a job with config ``raw``: the store from ``raw["tracking"]``, tags from ``job``."""
    from explorekit.experiments.tracking import git_commit, resolve_tracking_uri

    tracking = raw.get("tracking") or {}
    uri = resolve_tracking_uri(tracking.get("uri"), job.launch_dir) if tracking.get("backend", "none") == "mlflow" else None
    tags = {"git_commit": git_commit(), "job_num": str(job.job_num), "sweep_id": job.sweep_id,
            "overrides": " ".join(job.overrides), "config_key": key, "label": str(raw.get("label") or "")}
    return Tracking(uri, tracking.get("experiment", "explorekit"), tags)


def complete_result(tracking: Tracking, key: str, output_dir: Path) -> str | None:
    """Where a complete run of config ``key`` is: an MLflow run of the experiment, or ``output_dir``; None if none.

    A store that does not answer counts as holding none (the job then runs) and says so on stderr.
    """
    from explorekit.experiments.tracking import find_complete_run

    if tracking.uri:
        try:
            found = find_complete_run(tracking.uri, tracking.experiment, key)
        except Exception as exc:  # noqa: BLE001 - an unreachable store must not stop the sweep
            print(f"explorekit: cannot ask {tracking.uri} for complete runs ({type(exc).__name__}); running the job",
                  file=sys.stderr)
            found = None
        if found:
            return f"run {found}"
    return str(output_dir) if _complete_on_disk(output_dir, key) else None


def config_key(raw: dict[str, Any]) -> str:
    """A hash of everything that determines an episode's outcome (not where or how it is logged).

    That includes the bytes of every classifier checkpoint the config names (``null`` → the shipped
    one): a retrained checkpoint at the same path makes a new configuration, so a rerun does not skip it.
    It also includes ``code_digest()``: after a change to the engine or a bundled plugin, a sweep reruns
    its jobs instead of reusing results that the old code produced.
    """
    relevant = {k: v for k, v in raw.items() if k not in IGNORED_FOR_KEY}
    relevant["checkpoint_files"] = {where: _file_digest(path) for where, path in _checkpoints(relevant, "")}
    relevant["code"] = code_digest(CODE_ROOTS)
    return hashlib.sha256(json.dumps(relevant, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _checkpoints(node: Any, where: str) -> list[tuple[str, Path]]:
    if not isinstance(node, dict):
        return []
    found = []
    for key, value in node.items():
        if key == "checkpoint":
            from explorekit.nn.model import DEFAULT_CHECKPOINT

            found.append((where, Path(value).expanduser() if value else DEFAULT_CHECKPOINT))
        else:
            found += _checkpoints(value, f"{where}.{key}" if where else str(key))
    return found


@functools.lru_cache(maxsize=4)
def code_digest(roots: tuple[Path, ...]) -> str:
    """A hash of every Python source file under ``roots`` (names and bytes), computed once per process."""
    digest = hashlib.sha256()
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


def _file_digest(path: Path) -> str:
    if not path.is_file():
        return "missing"
    stat = path.stat()
    return _digest_of(str(path.resolve()), stat.st_size, stat.st_mtime_ns)


@functools.lru_cache(maxsize=8)
def _digest_of(path: str, size: int, mtime_ns: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _complete_on_disk(output_dir: Path, key: str) -> bool:
    path = output_dir / RESULT_FILE
    if not path.exists():
        return False
    summary = json.loads(path.read_text())
    return summary.get("status") != "failed" and summary.get("config_key") == key


def run_job(cfg: DictConfig, job: JobContext, observers: tuple[object, ...] = ()) -> dict[str, Any]:
    """Run (or skip) one job and return its summary.

    Outside a sweep, bad input raises its error (``runner.INPUT_ERRORS``) and a failed run raises
    ``JobFailed`` once its files are written; in a sweep both are recorded and the summary returned.

    In a sweep the job's state goes to ``sweep_progress``, with a heartbeat while it runs, and the
    sweep's counts are printed when it starts and ends; then the worker's freed heap goes back to the OS
    (``heap.release_free_heap``), so that its next job does not start from this one's peak.
    """
    if not job.multirun:
        with sigterm_ends_the_job() as stop:
            return _run(cfg, job, (*observers, stop))
    sweep_progress.record(job.sweep_dir, job.job_num, "running")
    print(f"[job {job.job_num}] started; {sweep_progress.progress_line(job.sweep_dir)}", flush=True)
    state = "failed"
    try:
        with sweep_progress.heartbeat(job.sweep_dir, job.job_num), sigterm_ends_the_job() as stop:
            summary = _run(cfg, job, (*observers, stop))
        state = {"skipped": "skipped", "failed": "failed"}.get(str(summary.get("status")), "done")
        return summary
    finally:
        sweep_progress.record(job.sweep_dir, job.job_num, state)
        print(f"[job {job.job_num}] {state}; {sweep_progress.progress_line(job.sweep_dir)}", flush=True)
        release_free_heap()


def _run(cfg: DictConfig, job: JobContext, observers: tuple[object, ...]) -> dict[str, Any]:
    from explorekit.experiments.tracking import MlflowObserver
    from explorekit.runner import run_episode

    raw, key = job_config(cfg)
    tracking = job_tracking(raw, key, job)
    if job.multirun:
        done = complete_result(tracking, key, job.output_dir)
        if done:
            print(f"[job {job.job_num}] skipped: a complete result exists ({done})")
            return {"status": "skipped", "config_key": key}
    mlflow = MlflowObserver(tracking.uri, tracking.experiment, tracking.tags) if tracking.uri else None
    try:
        result = run_episode(cfg, job.output_dir, observers=(*observers, *([mlflow] if mlflow else [])),
                             extra={"config_key": key})
    except Exception as exc:  # noqa: BLE001 - a crashed job (bad input included) is recorded, never lost, and the sweep goes on
        if not job.multirun:
            raise
        result = _record_failure(raw, key, job, exc, tracking, mlflow.run_id if mlflow else None)
    print(format_table(result))
    print(f"results in {job.output_dir}")
    if result.status == "failed":
        if not job.multirun:
            raise JobFailed(result)
        print(f"explorekit: job {job.job_num} failed: {result.reason}", file=sys.stderr)
    return result.summary()


def _record_failure(raw: dict[str, Any], key: str, job: JobContext, exc: Exception, tracking: Tracking,
                    run_id: str | None) -> RunResult:
    """Write a failed job's result, then log it when the store answers (into ``run_id`` if the episode had
    opened its run); returns the result."""
    from explorekit.experiments.tracking import log_run_folder

    result = failed_result(raw, f"{type(exc).__name__}: {exc}", traceback.format_exc())
    write_result(result, job.output_dir, [], extra={"config_key": key})
    if tracking.uri:
        try:
            log_run_folder(job.output_dir, tracking.uri, tracking.experiment, tracking.tags, run_id=run_id)
        except Exception as tracking_exc:  # noqa: BLE001 - the failure is on disk; tracking can be synced later
            print(f"explorekit: could not log the failed job to MLflow ({tracking_exc}); run `explorekit sync`",
                  file=sys.stderr)
    return result
