"""The ``explorekit`` command: ``run`` (the Hydra app), ``plugins`` and the report, sync and classifier commands.

The only place that exits: library code raises typed errors, and ``main`` and the Hydra task turn
them into a message and an exit status (2: bad input, 1: a failed run, or a sweep with a failed job).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from explorekit.experiments.comparison import ReportError
from explorekit.experiments.sync import SyncError
from explorekit.hookspecs import hookimpl
from explorekit.plugins import PluginError, default_registry
from explorekit.results import DecisionRecord, RunResult

USAGE = """usage: explorekit <command> [args]

commands:
  run [hydra overrides]   run one episode, or a sweep with -m (e.g. explorekit run -m strategy=nf,ig seed=0,1)
  plugins                 list every registered strategy, saliency provider, termination criterion,
                          simulator and map source, with the package that provides it
  report [--experiment E] [--sweep S] [--out DIR] [--compare A B]
                          Table I (Markdown, LaTeX, HTML), the progression plot and the +S(beta)
                          statistics from MLflow (--sweep alone finds its experiment; --compare: any two
                          configurations), logged as a "report" run in the experiment E-reports
  replay RUN_DIR [--out F.gif|F.mp4] [--every N] [--fps F]
                          an animation of a finished run (map, robot, frontiers by utility, saliency areas),
                          replayed from its result.json and checked against its decisions.jsonl
  sync [PATHS] [--uri U]  upload run folders missing from the tracking store (after an outage)
  evaluate-termination DIR [--checkpoint C] [--out O]
                          accuracy, precision, recall and F1 of the termination classifier on a folder
                          with EXPLORED/ and NOT_EXPLORED/ map images (or one of them: what can be computed)
  predict-termination PATH... [--checkpoint C] [--out O] [--saliency]
                          P(explored) of unlabelled map images (files or folders), a plot per run of
                          snapshots, and with --saliency each image's not-explored Grad-CAM heat
  saliency-agreement MANIFEST [--split val] [--checkpoint C] [--out O]
                          median Pearson correlation of that heat with the published classifier's
                          on a data-set manifest's maps, with overlays
"""

class ProgressBar:
    """A tqdm bar of coverage (%) with simulated time, updated after every decision."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.bar: Any = None

    @hookimpl
    def explorekit_run_start(self, run_info: dict[str, Any], output_dir: Path) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=100.0, desc=self.label, unit="%", bar_format="{desc}: {percentage:3.0f}%|{bar}| {postfix}")

    @hookimpl
    def explorekit_decision(self, record: DecisionRecord) -> None:
        self.bar.n = round(100.0 * record.coverage, 1)
        self.bar.set_postfix_str(f"sim {record.time_s:7.1f} s, decision {record.decision}")

    @hookimpl
    def explorekit_run_end(self, result: RunResult, output_dir: Path) -> None:
        self.bar.n = round(100.0 * result.final_coverage, 1)
        self.bar.refresh()
        self.bar.close()


class ProgressLines:
    """One line each time a sweep job's coverage passes another quarter, with the simulated time.

    Sweep jobs share one terminal (joblib, submitit), where progress bars would interleave.
    """

    def __init__(self, label: str, step: float = 0.25) -> None:
        self.label, self.step, self.next = label, step, step

    @hookimpl
    def explorekit_decision(self, record: DecisionRecord) -> None:
        if record.coverage >= self.next:
            print(f"{self.label}: coverage {100 * record.coverage:.0f}% at sim {record.time_s:.0f} s (decision {record.decision})",
                  flush=True)
            while self.next <= record.coverage:
                self.next += self.step


def _progress(label: str, job_num: int, multirun: bool) -> ProgressBar | ProgressLines:
    """A bar on a terminal; plain lines for sweep jobs (which share one terminal) and for output to a file or pipe,
    where the updates of a bar would pile up into one line."""
    if multirun:
        return ProgressLines(f"[job {job_num}] {label}")
    return ProgressBar(label) if sys.stderr.isatty() else ProgressLines(label, step=0.1)


def _hydra_task(cfg: DictConfig) -> dict[str, Any]:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from explorekit.experiments.jobs import JobContext, JobFailed, run_job
    from explorekit.runner import INPUT_ERRORS

    hydra_cfg = HydraConfig.get()
    multirun = hydra_cfg.mode == RunMode.MULTIRUN
    job = JobContext(
        output_dir=Path(cfg.output_dir or hydra_cfg.runtime.output_dir),
        launch_dir=Path(hydra_cfg.runtime.cwd),
        multirun=multirun,
        job_num=int(hydra_cfg.job.num) if multirun else 0,
        sweep_id=str(hydra_cfg.sweep.dir) if multirun else "",
        overrides=tuple(hydra_cfg.overrides.task),
    )
    observers: tuple[object, ...] = ()
    label = f"{cfg.map.get('id') or 'map'} {cfg.get('label') or cfg.strategy.get('name')} seed {cfg.seed}"
    if cfg.runner.progress:
        observers = (_progress(label, job.job_num, multirun),)
    try:
        return run_job(cfg, job, observers)
    except INPUT_ERRORS as exc:
        print(f"explorekit: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except JobFailed as exc:
        print(f"explorekit: job {job.job_num} failed: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


def run(argv: list[str]) -> None:
    """The Hydra app behind ``explorekit run``."""
    import hydra

    from explorekit.config import conf_dir
    from explorekit.experiments.sweep_progress import last_sweep_counts
    from explorekit.overrides import check_overrides
    from explorekit.validation import ConfigError

    try:
        check_overrides(argv, default_registry())
    except ConfigError as exc:
        print(f"explorekit: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    app = hydra.main(config_path=str(conf_dir()), config_name="config", version_base="1.3")(_hydra_task)
    sys.argv = ["explorekit run", *argv]
    app()
    counts = last_sweep_counts()
    if counts and counts["failed"]:
        print(f"explorekit: {counts['failed']} job(s) of the sweep failed; rerun the sweep to run them again", file=sys.stderr)
        raise SystemExit(1)


def list_plugins() -> None:
    """Print every registered component with the plugin and distribution providing it."""
    rows = [(c.kind, c.name, c.plugin, c.distribution) for c in default_registry().all()]
    heads = ("kind", "name", "plugin", "package")
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(heads)]
    for row in [heads, *rows]:
        print("  ".join(v.ljust(w) for v, w in zip(row, widths)).rstrip())


def main(argv: list[str] | None = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help", "help"):
        print(USAGE)
        return
    command, rest = args[0], args[1:]
    try:
        if command == "run":
            run(rest)
        elif command == "plugins":
            list_plugins()
        elif command == "report":
            from explorekit.experiments.report import main as report_main

            report_main(rest)
        elif command == "evaluate-termination":
            from training.evaluate import main as evaluate_main

            raise SystemExit(evaluate_main(rest))
        elif command == "predict-termination":
            from training.predict import main as predict_main

            raise SystemExit(predict_main(rest))
        elif command == "saliency-agreement":
            from training.predict import agreement_main

            raise SystemExit(agreement_main(rest))
        elif command == "replay":
            from explorekit.experiments.replay import ReplayError
            from explorekit.experiments.replay import main as replay_main

            try:
                replay_main(rest)
            except ReplayError as exc:
                print(f"explorekit: error: {exc}", file=sys.stderr)
                raise SystemExit(2) from None
        elif command == "sync":
            from explorekit.experiments.sync import main as sync_main

            sync_main(rest)
        else:
            print(f"explorekit: unknown command {command!r}\n\n{USAGE}", file=sys.stderr)
            raise SystemExit(2)
    except (PluginError, ReportError, SyncError) as exc:
        print(f"explorekit: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
