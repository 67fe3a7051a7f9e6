"""MLflow tracking of runs: opened when the episode starts, completed from the run's result files.

The MLflow run is created when the episode starts (status ``RUNNING``, params and tags set), so a
running job shows in the UI. Its metrics and artifacts are logged *from its folder* (``result.json``,
``curve.csv`` and the artifacts) after the runner wrote them, so a tracking failure never loses a
result: the folder can be logged later. The URI is resolved to an absolute path once; it never
depends on a job's working directory.
"""

from __future__ import annotations

import functools
import json
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from explorekit.experiments.job_signals import REASON as SIGTERM_REASON
from explorekit.hookspecs import hookimpl
from explorekit.results import CURVE_FILE, RESULT_FILE, RunResult, read_curve

ARTIFACTS = ("result.json", "curve.csv", "decisions.jsonl", "final_map.png")
RETRIES = 5
T = TypeVar("T")


def resolve_tracking_uri(uri: str | None, base_dir: Path | str) -> str:
    """``None`` → ``sqlite:///<base_dir>/mlflow.db``; a relative sqlite path → absolute under ``base_dir``."""
    base = Path(base_dir).resolve()
    if not uri:
        return f"sqlite:///{base / 'mlflow.db'}"
    if uri.startswith("sqlite:///") and not uri.startswith("sqlite:////"):
        path = Path(uri[len("sqlite:///") :])
        if not path.is_absolute():
            return f"sqlite:///{base / path}"
    return uri


def _artifact_root(uri: str) -> str | None:
    if uri.startswith("sqlite:///"):
        return (Path(uri[len("sqlite:///") :]).parent / "mlartifacts").as_uri()
    return None


def tracking_client(uri: str) -> Any:
    """An ``MlflowClient`` of the store at ``uri`` (mlflow is imported on first use)."""
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=uri)


def with_retries(action: Callable[[], T]) -> T:
    """Retry an MLflow call a few times: concurrent SQLite writers can briefly lock the database."""
    for attempt in range(RETRIES):
        try:
            return action()
        except Exception:
            if attempt == RETRIES - 1:
                raise
            time.sleep(0.2 * 2**attempt)
    raise AssertionError("unreachable")


def ensure_experiment(uri: str, name: str) -> str:
    """The id of experiment ``name`` at ``uri``, created (with an absolute artifact root) if missing."""
    client = tracking_client(uri)

    def get_or_create() -> str:
        found = client.get_experiment_by_name(name)
        if found is not None:
            return found.experiment_id
        root = _artifact_root(uri)
        return client.create_experiment(name, artifact_location=f"{root}/{name}" if root else None)

    return with_retries(get_or_create)


SOURCE_TREE = Path(__file__).resolve().parents[2]


@functools.cache
def git_commit() -> str:
    """The commit of the explorekit checkout that runs (not of the folder a sweep is launched from), with
    ``-dirty`` when its ``explorekit/`` or ``plugins/`` sources differ from it; "unknown" for an installed copy."""

    def git(*args: str) -> str:
        try:
            done = subprocess.run(["git", *args], cwd=SOURCE_TREE, capture_output=True, text=True, timeout=5, check=False)
        except OSError:
            return ""
        return done.stdout.strip() if done.returncode == 0 else ""

    commit = git("rev-parse", "HEAD")
    if not commit:
        return "unknown"
    return commit + ("-dirty" if git("status", "--porcelain", "--untracked-files=no", "--", "explorekit", "plugins") else "")


def config_label(config: dict[str, Any]) -> str:
    """The configuration's label: the config's ``label`` (``+variant=...``), else the strategy with +S(β) (NF, IG+S(2))."""
    from explorekit.experiments.comparison import label_for

    strategy = (config.get("strategy") or {}).get("name", "?")
    return str(config.get("label") or label_for(str(strategy), float(config.get("beta") or 0.0)))


def run_name(run_info: dict[str, Any]) -> str:
    """A name that tells an episode's runs apart: map, configuration label, saliency provider when one runs,
    and seed: ``kth_50052750 NF+S(-2) gradcam seed0``."""
    config = run_info.get("config") or {}
    saliency = (config.get("saliency") or {}).get("name", "none")
    return " ".join([str(run_info["map_id"]), config_label(config), *([saliency] if saliency != "none" else []),
                     f"seed{run_info['seed']}"])


def flatten(tree: Any, prefix: str = "") -> dict[str, str]:
    """``{"a": {"b": 1}}`` → ``{"a.b": "1"}``: the config as MLflow params."""
    if isinstance(tree, dict):
        items: dict[str, str] = {}
        for key, value in tree.items():
            items.update(flatten(value, f"{prefix}{key}."))
        return items
    return {prefix.rstrip("."): json.dumps(tree) if isinstance(tree, (list, tuple)) else str(tree)}


def start_run(run_dir: Path | str, uri: str, experiment: str, run_info: dict[str, Any], tags: dict[str, str] | None = None,
              start_ms: int | None = None) -> str:
    """Create the MLflow run of the episode in ``run_dir`` (status ``RUNNING``, started at ``start_ms``, else now)
    with its params and tags; ``run_info`` holds ``map_id``, ``seed`` and ``config``. The ``label`` param is the
    configuration's label, derived from the strategy and β where the config sets none. Returns the run id."""
    from mlflow.entities import Param

    client = tracking_client(uri)
    experiment_id = ensure_experiment(uri, experiment)
    all_tags = {"run_dir": str(Path(run_dir).resolve()), "map_id": str(run_info["map_id"]), "status": "running", **(tags or {})}
    run = with_retries(lambda: client.create_run(experiment_id, start_time=start_ms, tags=all_tags, run_name=run_name(run_info)))
    config = {**run_info["config"], "label": config_label(run_info["config"])}
    params = [Param(k, v[:6000]) for k, v in flatten(config).items()]
    for i in range(0, len(params), 100):
        with_retries(lambda chunk=params[i : i + 100]: client.log_batch(run.info.run_id, params=chunk))
    return run.info.run_id


def log_run_folder(run_dir: Path | str, uri: str, experiment: str, tags: dict[str, str] | None = None,
                   run_id: str | None = None) -> str:
    """Log one finished run folder to MLflow, into the open run ``run_id`` or a new one; returns the run id.

    The ``coverage`` metric carries the whole curve with step = simulated seconds (the last sample
    of each second); ``A_x``, ``T_bar``, ``path_length_m`` and per-component times are single values.
    """
    from mlflow.entities import Metric, RunTag

    run_dir = Path(run_dir)
    summary = json.loads((run_dir / RESULT_FILE).read_text())
    curve = read_curve(run_dir / CURVE_FILE)
    client = tracking_client(uri)
    # A folder logged after the fact (explorekit sync) keeps the times it ran: it ended when result.json was written.
    end_ms = int((run_dir / RESULT_FILE).stat().st_mtime * 1000) if run_id is None else None
    if run_id is None:
        start_ms = None if end_ms is None else end_ms - int(1000 * float(summary.get("wall_time_s", 0.0)))
        run_id = start_run(run_dir, uri, experiment, summary, tags, start_ms=start_ms)
    now = int(time.time() * 1000)
    per_second: dict[int, float] = {}
    for t, c in zip(curve.time_s, curve.coverage):
        per_second[int(round(float(t)))] = float(c)
    metrics = [Metric("coverage", value, now, step) for step, value in sorted(per_second.items())]
    scalars = {key: value for key, value in summary["a_x"].items() if value is not None}
    scalars.update({"path_length_m": summary["path_length_m"], "sim_time_s": summary["sim_time_s"],
                    "wall_time_s": summary["wall_time_s"], "final_coverage": summary["final_coverage"],
                    "decisions": summary["decisions"], "peak_rss_mb": summary.get("peak_rss_mb", 0.0)})
    if summary.get("t_bar") is not None:
        scalars["T_bar"] = summary["t_bar"]
    if summary.get("reachable_m2"):
        scalars["reachable_m2"] = summary["reachable_m2"]
    scalars.update({f"saliency_{key}": value for key, value in summary.get("saliency_structure", {}).items()})
    scalars.update({f"time_{name}_s": value for name, value in summary["timings_s"].items()})
    metrics += [Metric(name, float(value), now, 0) for name, value in scalars.items()]
    for i in range(0, len(metrics), 1000):
        with_retries(lambda chunk=metrics[i : i + 1000]: client.log_batch(run_id, metrics=chunk))
    with_retries(lambda: client.log_batch(run_id, tags=[RunTag("explorekit.status", summary["status"]),
                                                        RunTag("status", summary["status"])]))
    _log_artifacts(client, run_id, run_dir)
    with_retries(lambda: client.set_terminated(run_id, status=terminal_status(summary), end_time=end_ms))
    return run_id


def terminal_status(summary: dict[str, Any]) -> str:
    """MLflow's end status for a run record: ``KILLED`` for a run the scheduler ended (the job's own record
    of its SIGTERM, or the sweep's record of a killed job), ``FAILED`` for another failure, else ``FINISHED``.

    The dying job and the sweep that saw it killed both log its run, in either order; they must agree."""
    if summary["status"] != "failed":
        return "FINISHED"
    return "KILLED" if "scheduler_state" in summary or summary.get("reason") == SIGTERM_REASON else "FAILED"


def _log_artifacts(client: Any, run_id: str, run_dir: Path) -> None:
    for name in ARTIFACTS:
        if (run_dir / name).exists():
            with_retries(lambda path=run_dir / name: client.log_artifact(run_id, str(path)))
    for extra in sorted(run_dir.glob("overlays/*.png")):
        with_retries(lambda path=extra: client.log_artifact(run_id, str(path), artifact_path="overlays"))


def mark_killed(run_dir: Path | str, uri: str, experiment: str, tags: dict[str, str], state: str, since_s: float) -> str:
    """Set the MLflow run of ``run_dir`` that a sweep started at ``since_s`` to ``KILLED``, tagged with the
    scheduler's ``state``; a run the job left ``RUNNING`` gets the folder's record first, and a job killed
    before it opened its run gets one. Returns the run id."""
    from mlflow.entities import RunTag

    run_dir = Path(run_dir).resolve()
    client = tracking_client(uri)
    experiment_id = ensure_experiment(uri, experiment)
    runs = with_retries(lambda: client.search_runs(
        [experiment_id], filter_string=f"tags.run_dir = '{run_dir}' and attributes.start_time >= {int(since_s * 1000)}",
        order_by=["attributes.start_time DESC"], max_results=1))
    if runs and runs[0].info.status != "RUNNING":
        run_id = runs[0].info.run_id
        _log_artifacts(client, run_id, run_dir)
    else:
        run_id = log_run_folder(run_dir, uri, experiment, tags, run_id=runs[0].info.run_id if runs else None)
    with_retries(lambda: client.log_batch(run_id, tags=[RunTag("explorekit.status", "failed"), RunTag("status", "failed"),
                                                        RunTag("scheduler_state", state)]))
    with_retries(lambda: client.set_terminated(run_id, status="KILLED"))
    return run_id


class MlflowObserver:
    """A per-run pluggy plugin: opens the MLflow run when the episode starts, logs the run folder into it
    once the run's files are written."""

    def __init__(self, uri: str, experiment: str, tags: dict[str, str] | None = None) -> None:
        self.uri = uri
        self.experiment = experiment
        self.tags = dict(tags or {})
        self.run_id: str | None = None
        self.error: str | None = None

    def _warn(self, exc: Exception, output_dir: Path) -> None:
        self.error = f"{type(exc).__name__}: {exc}"
        print(f"explorekit: MLflow logging failed ({self.error}); the run is kept in {output_dir}, "
              "upload it later with `explorekit sync`", file=sys.stderr)

    @hookimpl
    def explorekit_run_start(self, run_info: dict[str, Any], output_dir: Path) -> None:
        try:
            self.run_id = start_run(output_dir, self.uri, self.experiment, run_info, self.tags)
        except Exception as exc:  # noqa: BLE001 - a tracking outage must not fail the run; the end logs it anew
            self._warn(exc, output_dir)

    @hookimpl
    def explorekit_run_end(self, result: RunResult, output_dir: Path) -> None:
        try:
            self.run_id = log_run_folder(output_dir, self.uri, self.experiment, self.tags, run_id=self.run_id)
        except Exception as exc:  # noqa: BLE001 - the result is on disk; a tracking outage must not fail the run
            self._warn(exc, output_dir)


def find_complete_run(uri: str, experiment: str, config_key: str) -> str | None:
    """The id of a finished, non-failed run of ``experiment`` with this config key, if there is one."""
    client = tracking_client(uri)
    found = with_retries(lambda: client.get_experiment_by_name(experiment))
    if found is None:
        return None
    runs = with_retries(lambda: client.search_runs(
        [found.experiment_id],
        filter_string=f"tags.config_key = '{config_key}' and attributes.status = 'FINISHED'",
        max_results=5,
    ))
    for run in runs:
        if run.data.tags.get("explorekit.status") != "failed":
            return run.info.run_id
    return None


class PrepareTracking(Callback):
    """Hydra callback: creates the MLflow experiment in the launching process, before any job starts."""

    def _prepare(self, config: DictConfig) -> None:
        tracking = config.get("tracking") or {}
        if tracking.get("backend") != "mlflow":
            return
        uri = resolve_tracking_uri(tracking.get("uri"), config.hydra.runtime.cwd)
        ensure_experiment(uri, tracking.get("experiment", "explorekit"))

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._prepare(config)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._prepare(config)
