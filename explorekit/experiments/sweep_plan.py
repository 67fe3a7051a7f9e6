"""A sweep's jobs before submission: each configuration's folder, config key and tracking, and which of
them already have a complete run, so that a cluster sweep submits only the rest."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.types import HydraContext
from omegaconf import DictConfig, open_dict

from explorekit.experiments.jobs import JobContext, Tracking, complete_result, job_config, job_tracking


@dataclass(frozen=True)
class JobPlan:
    """One configuration of a sweep as its job will see it: number, overrides, folder, config and key.

    ``overrides`` are the sweeper's, as the launcher passes them to the job.
    """

    context: JobContext
    raw: dict[str, Any]
    key: str
    tracking: Tracking
    overrides: tuple[str, ...]

    @property
    def num(self) -> int:
        return self.context.job_num

    @property
    def output_dir(self) -> Path:
        return self.context.output_dir


def plan_job(hydra_context: HydraContext, config: DictConfig, overrides: list[str], num: int) -> JobPlan:
    """The plan of job ``num``: its sweep config composed as the job will compose it, with the same key."""
    sweep_config = hydra_context.config_loader.load_sweep_config(config, list(overrides))
    with open_dict(sweep_config.hydra.job):
        sweep_config.hydra.job.num = num
    HydraConfig.instance().set_config(sweep_config)
    launch_dir = Path.cwd()
    sweep_dir = Path(str(sweep_config.hydra.sweep.dir))
    task_cfg = copy.deepcopy(sweep_config)
    with open_dict(task_cfg):
        del task_cfg["hydra"]
    raw, key = job_config(task_cfg)
    output_dir = Path(raw.get("output_dir") or (sweep_dir / str(sweep_config.hydra.sweep.subdir)))
    context = JobContext(
        output_dir=(output_dir if output_dir.is_absolute() else launch_dir / output_dir).resolve(),
        launch_dir=launch_dir,
        multirun=True,
        job_num=num,
        sweep_id=str(sweep_dir),
        overrides=tuple(sweep_config.hydra.overrides.task),
    )
    return JobPlan(context, raw, key, job_tracking(raw, key, context), tuple(overrides))


def already_complete(plan: JobPlan) -> str | None:
    """Where a complete run of ``plan``'s configuration is (an MLflow run or its folder), if one is."""
    return complete_result(plan.tracking, plan.key, plan.output_dir)
