"""MLflow tracking of finished runs, read back from their result files.

A run is logged *from its folder* (``result.json``, ``curve.csv`` and the artifacts), after the
runner wrote them, so a tracking failure never loses a result: the folder can be logged later.
The URI is resolved to an absolute path once; it never depends on a job's working directory.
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


@functools.cache
def git_commit(folder: str) -> str:
    """The commit checked out in ``folder``, or "unknown" outside a git checkout."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=folder, capture_output=True, text=True, timeout=5, check=False)
    except OSError:
        return "unknown"
    return out.stdout.strip() or "unknown"


def flatten(tree: Any, prefix: str = "") -> dict[str, str]:
    """``{"a": {"b": 1}}`` → ``{"a.b": "1"}``: the config as MLflow params."""
    if isinstance(tree, dict):
        items: dict[str, str] = {}
        for key, value in tree.items():
            items.update(flatten(value, f"{prefix}{key}."))
        return items
    return {prefix.rstrip("."): json.dumps(tree) if isinstance(tree, (list, tuple)) else str(tree)}


def log_run_folder(run_dir: Path | str, uri: str, experiment: str, tags: dict[str, str] | None = None) -> str:
    """Log one finished run folder to MLflow; returns the MLflow run id.

    The ``coverage`` metric carries the whole curve with step = simulated seconds (the last sample
    of each second); ``A_x``, ``T_bar``, ``path_length_m`` and per-component times are single values.
    """
    from mlflow.entities import Metric, Param, RunTag

    run_dir = Path(run_dir)
    summary = json.loads((run_dir / RESULT_FILE).read_text())
    curve = read_curve(run_dir / CURVE_FILE)
    client = tracking_client(uri)
    experiment_id = ensure_experiment(uri, experiment)
    all_tags = {"run_dir": str(run_dir.resolve()), "map_id": summary["map_id"], "status": summary["status"], **(tags or {})}
    run = with_retries(lambda: client.create_run(experiment_id, tags=all_tags, run_name=f"{summary['map_id']}-seed{summary['seed']}"))
    run_id = run.info.run_id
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
    params = [Param(k, v[:6000]) for k, v in flatten(summary["config"]).items()]
    for i in range(0, len(metrics), 1000):
        with_retries(lambda chunk=metrics[i : i + 1000]: client.log_batch(run_id, metrics=chunk))
    for i in range(0, len(params), 100):
        with_retries(lambda chunk=params[i : i + 100]: client.log_batch(run_id, params=chunk))
    with_retries(lambda: client.log_batch(run_id, tags=[RunTag("explorekit.status", summary["status"])]))
    for name in ARTIFACTS:
        if (run_dir / name).exists():
            with_retries(lambda path=run_dir / name: client.log_artifact(run_id, str(path)))
    for extra in sorted(run_dir.glob("overlays/*.png")):
        with_retries(lambda path=extra: client.log_artifact(run_id, str(path), artifact_path="overlays"))
    with_retries(lambda: client.set_terminated(run_id, status="FAILED" if summary["status"] == "failed" else "FINISHED"))
    return run_id


class MlflowObserver:
    """A per-run pluggy plugin that logs the run folder to MLflow once the run's files are written."""

    def __init__(self, uri: str, experiment: str, tags: dict[str, str] | None = None) -> None:
        self.uri = uri
        self.experiment = experiment
        self.tags = dict(tags or {})
        self.run_id: str | None = None
        self.error: str | None = None

    @hookimpl
    def explorekit_run_end(self, result: RunResult, output_dir: Path) -> None:
        try:
            self.run_id = log_run_folder(output_dir, self.uri, self.experiment, self.tags)
        except Exception as exc:  # noqa: BLE001 - the result is on disk; a tracking outage must not fail the run
            self.error = f"{type(exc).__name__}: {exc}"
            print(f"explorekit: MLflow logging failed ({self.error}); the run is kept in {output_dir}, "
                  "upload it later with `explorekit sync`", file=sys.stderr)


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
