"""``explorekit sync``: upload the run folders that a tracking outage kept off the MLflow server.

A folder counts as uploaded when the store already holds a run tagged with its absolute path
(``run_dir``), so syncing twice uploads nothing the second time.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from explorekit.experiments.tracking import ensure_experiment, log_run_folder, resolve_tracking_uri, tracking_client, with_retries
from explorekit.results import RESULT_FILE


class SyncError(ValueError):
    """``explorekit sync`` was given nothing it can read: the message names the missing folders."""


def run_folders(roots: list[Path]) -> list[Path]:
    """Every folder under ``roots`` that holds a finished run's ``result.json``, sorted."""
    found = set()
    for root in roots:
        if (root / RESULT_FILE).exists():
            found.add(root.resolve())
        found.update(p.parent.resolve() for p in root.rglob(RESULT_FILE))
    return sorted(found)


def is_logged(uri: str, experiment: str, run_dir: Path) -> bool:
    """Whether the store holds a *complete* run of ``run_dir`` (finished, failed, or killed by the scheduler
    and so marked by its sweep); incomplete ones (an upload cut off by the outage, or a run its job left
    RUNNING) are deleted so that the re-upload leaves exactly one."""
    client = tracking_client(uri)
    exp = with_retries(lambda: client.get_experiment_by_name(experiment))
    if exp is None:
        return False
    runs = with_retries(lambda: client.search_runs([exp.experiment_id], filter_string=f"tags.run_dir = '{run_dir}'"))
    if any(r.info.status in ("FINISHED", "FAILED", "KILLED") for r in runs):
        return True
    for run in runs:
        with_retries(lambda rid=run.info.run_id: client.delete_run(rid))
    return False


def sync(roots: list[Path], uri: str, experiment: str | None = None) -> tuple[list[Path], list[Path]]:
    """Log every run folder under ``roots`` that ``uri`` lacks; returns (uploaded, already there)."""
    uploaded, present = [], []
    for folder in run_folders(roots):
        summary = json.loads((folder / RESULT_FILE).read_text())
        name = experiment or (summary.get("config", {}).get("tracking") or {}).get("experiment") or "explorekit"
        ensure_experiment(uri, name)
        if is_logged(uri, name, folder):
            present.append(folder)
            continue
        tags = {"config_key": str(summary.get("config_key", "")), "label": str(summary.get("config", {}).get("label") or ""),
                "synced": "true"}
        log_run_folder(folder, uri, name, tags)
        uploaded.append(folder)
    return uploaded, present


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="explorekit sync", description=__doc__)
    parser.add_argument("paths", nargs="*", default=["outputs", "multirun"], help="run folders or folders holding them")
    parser.add_argument("--uri", default=None, help="tracking URI (default: sqlite:///<cwd>/mlflow.db)")
    parser.add_argument("--experiment", default=None, help="log into this experiment (default: each run's own)")
    args = parser.parse_args(argv)
    roots = [Path(p) for p in args.paths]
    missing = [str(p) for p in roots if not p.exists()]
    if missing and len(missing) == len(roots):
        raise SyncError(f"none of {', '.join(missing)} exists")
    uri = resolve_tracking_uri(args.uri, Path.cwd())
    uploaded, present = sync([p for p in roots if p.exists()], uri, args.experiment)
    print(f"synced {len(uploaded)} run(s) to {uri}; {len(present)} already there")
