"""``hydra/launcher=slurm``: submitit's SLURM launcher with explorekit's sweep guarantees.

It takes every option of ``submitit_slurm`` (``partition``, ``timeout_min``, ``cpus_per_task``...) and
two of its own: ``lost_margin_min``, how long past ``timeout_min`` a job may run (or stay unaccounted
for) before the sweep declares it lost, and ``poll_s``, how often it asks SLURM. The jobs run exactly as
under ``submitit_slurm`` (SIGUSR2 still checkpoints and requeues where submitit does); the sweep-level
logic (skip before submission, waiting, records of killed jobs) is ``explorekit.experiments.slurm_sweep``.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, filter_overrides
from hydra_plugins.hydra_submitit_launcher.config import BaseQueueConf, SlurmQueueConf
from hydra_plugins.hydra_submitit_launcher.submitit_launcher import SlurmLauncher
from omegaconf import OmegaConf


@dataclass
class SlurmSweepConf(SlurmQueueConf):
    """``submitit_slurm``'s options, plus when a job counts as lost and how often SLURM is asked."""

    _target_: str = "hydra_plugins.explorekit_slurm.launcher.SlurmSweepLauncher"
    lost_margin_min: float = 5.0
    poll_s: float = 5.0


ConfigStore.instance().store(group="hydra/launcher", name="slurm", node=SlurmSweepConf, provider="explorekit")


class SlurmSweepLauncher(SlurmLauncher):
    """Submits only the configurations without a complete run and returns once every job has a record."""

    def __init__(self, lost_margin_min: float = 5.0, poll_s: float = 5.0, **params: Any) -> None:
        super().__init__(**params)
        for key, value in (("timeout_min", self.params.get("timeout_min")), ("lost_margin_min", lost_margin_min), ("poll_s", poll_s)):
            if not isinstance(value, (int, float)) or not value > 0:
                raise ValueError(f"hydra.launcher.{key}={value!r} must be a positive number")
        self.lost_margin_min, self.poll_s = float(lost_margin_min), float(poll_s)

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        from explorekit.experiments.slurm_sweep import WatchLimits, run_sweep
        from explorekit.experiments.sweep_plan import plan_job

        assert self.config is not None and self.hydra_context is not None
        limits = WatchLimits(float(self.params["timeout_min"]) * 60, self.lost_margin_min * 60, self.poll_s)
        plans = [plan_job(self.hydra_context, self.config, list(overrides), initial_job_idx + i)
                 for i, overrides in enumerate(job_overrides)]
        Path(str(self.config.hydra.sweep.dir)).mkdir(parents=True, exist_ok=True)
        return run_sweep(plans, self._submit, limits)

    def _submit(self, plans: list[Any]) -> list[Any]:
        """Submit one array job for ``plans`` (``JobPlan``s), as ``submitit_slurm`` submits a sweep."""
        import submitit

        executor = submitit.AutoExecutor(cluster=self._EXECUTOR, folder=self.params["submitit_folder"],
                                         **{f"{self._EXECUTOR}_max_num_timeout": self.params["max_num_timeout"]})
        queue_keys = set(OmegaConf.structured(BaseQueueConf).keys())
        executor.update_parameters(**{key if key in queue_keys else f"{self._EXECUTOR}_{key}": value
                                      for key, value in self.params.items()
                                      if key not in ("submitit_folder", "max_num_timeout")})
        state = Singleton.get_state()
        args = [(list(plan.overrides), "hydra.sweep.dir", plan.num, f"job_id_for_{plan.num}", state) for plan in plans]
        for plan in plans:
            print(f"\t#{plan.num} : {' '.join(filter_overrides(list(plan.overrides)))}", flush=True)
        return executor.map_array(self, *zip(*args))
