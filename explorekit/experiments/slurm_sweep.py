"""A SLURM sweep that ends with a record of every job (the ``hydra/launcher=slurm`` launcher's logic).

Configurations that already have a complete run are counted ``skipped`` and never submitted. The sweep
then watches the array itself, instead of waiting on submitit (which hangs without accounting and aborts
on the first killed job with it): each poll asks SLURM for the jobs' states (``slurm.job_states``). A job
that ends ``COMPLETED`` with its result file returns its own summary; one that the scheduler ended
(``CANCELLED``, ``TIMEOUT``, ``OUT_OF_MEMORY``, ``NODE_FAIL``...) is recorded ``failed`` with that state
(``killed_jobs``). A job the scheduler no longer lists, without a result and whose heartbeat stopped, or
one still running past its time limit plus a margin, is declared lost (and cancelled) rather than waited on.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra.core.utils import JobReturn, JobStatus

from explorekit.experiments import slurm, sweep_progress
from explorekit.experiments.killed_jobs import log_tail, record_killed
from explorekit.experiments.sweep_plan import JobPlan, already_complete

RESULT_GRACE_S = 30.0


@dataclass(frozen=True)
class WatchLimits:
    """How the sweep waits: the jobs' time limit, the margin past it before a job is lost, the poll period."""

    time_limit_s: float
    margin_s: float
    poll_s: float


@dataclass(frozen=True)
class Ending:
    """How a job ended: the scheduler's state, and for a job without its own record the reason it failed."""

    state: str
    reason: str | None = None


@dataclass
class Watch:
    """A submitted job (a submitit ``Job``) and what the sweep has seen of it so far."""

    plan: JobPlan
    job: Any
    running_since: float | None = None
    unlisted_since: float | None = None


def run_sweep(plans: list[JobPlan], submit: Callable[[list[JobPlan]], list[Any]], limits: WatchLimits) -> list[JobReturn]:
    """Skip the complete configurations, submit the others with ``submit``, wait until every job has a
    record, and return one ``JobReturn`` per plan, in order."""
    summaries: dict[int, dict[str, Any]] = {}
    to_submit = []
    for plan in plans:
        found = already_complete(plan)
        if found:
            sweep_progress.record(plan.context.sweep_dir, plan.num, "skipped")
            print(f"[job {plan.num}] skipped before submission: a complete result exists ({found})", flush=True)
            summaries[plan.num] = {"status": "skipped", "config_key": plan.key}
        else:
            to_submit.append(plan)
    if to_submit:
        since_s = time.time()
        watches = [Watch(plan, job) for plan, job in zip(to_submit, submit(to_submit))]
        print(f"submitted {len(watches)} job(s): {', '.join(w.job.job_id for w in watches)}", flush=True)
        for watch, ending in wait_for(watches, limits):
            summaries[watch.plan.num] = _settle(watch, ending, since_s)
    return [JobReturn(overrides=list(p.overrides), working_dir=str(p.output_dir), status=JobStatus.COMPLETED,
                      _return_value=summaries[p.num]) for p in plans]


def wait_for(watches: list[Watch], limits: WatchLimits) -> list[tuple[Watch, Ending]]:
    """Poll SLURM until each job has ended (or is lost); returns each job with its ending, as they ended."""
    pending, ended, unreachable = list(watches), [], False
    while pending:
        try:
            states: dict[str, str] = slurm.job_states([w.job.job_id for w in pending])
            unreachable = False
        except slurm.SchedulerUnreachable as exc:
            if not unreachable:
                print(f"explorekit: {exc}; going by the jobs' own files until it answers", file=sys.stderr, flush=True)
            states, unreachable = {}, True
        now, still = time.time(), []
        for watch in pending:
            ending = _ending(watch, states.get(watch.job.job_id), now, limits)
            if ending is None:
                still.append(watch)
            else:
                ended.append((watch, ending))
        pending = still
        if pending:
            time.sleep(limits.poll_s)
    return ended


def _ending(watch: Watch, state: str | None, now: float, limits: WatchLimits) -> Ending | None:
    """``watch``'s ending if it has ended, else None (and the times it was first seen running or unlisted)."""
    has_result = Path(watch.job.paths.result_pickle).exists()
    if state is not None and slurm.is_active(state):
        watch.unlisted_since = None
        if slurm.base_state(state) == "RUNNING":
            watch.running_since = watch.running_since or now
        elif slurm.base_state(state) in ("PENDING", "REQUEUED"):
            watch.running_since = None  # requeued: its time limit starts again
        if watch.running_since is not None and now - watch.running_since > limits.time_limit_s + limits.margin_s:
            watch.job.cancel(check=False)
            return Ending("LOST", f"lost: still {state} {(now - watch.running_since) / 60:.1f} min after it started, past its "
                                  f"time limit of {limits.time_limit_s / 60:g} min and a margin of {limits.margin_s / 60:g} min")
        return None
    if state is not None and state != slurm.GONE:
        base = slurm.base_state(state)
        if base == "COMPLETED" and not has_result and not _waited(watch, now, RESULT_GRACE_S):
            return None  # a shared file system may show the result file a little later
        if base == "COMPLETED" and has_result:
            return Ending(state)
        return Ending(state, f"killed by the scheduler ({state})" if base != "FAILED" else f"the job failed ({state})")
    if has_result:
        return Ending("COMPLETED")
    beat = sweep_progress.last_beat(watch.plan.context.sweep_dir, watch.plan.num)
    if beat is not None and now - beat < sweep_progress.HEARTBEAT_STALE_S:
        return None
    if not _waited(watch, now, limits.margin_s):
        return None
    return Ending("LOST", "lost: the scheduler no longer lists the job, it left no result and its heartbeat stopped")


def _waited(watch: Watch, now: float, grace_s: float) -> bool:
    """Whether ``watch`` has been without a listing (or a result) for ``grace_s`` seconds."""
    watch.unlisted_since = watch.unlisted_since or now
    return now - watch.unlisted_since >= grace_s


def _own_summary(watch: Watch) -> dict[str, Any] | None:
    """The summary the job returned, if it left a result file that holds one."""
    if not Path(watch.job.paths.result_pickle).exists():
        return None
    try:
        return watch.job.results()[0].return_value
    except Exception:  # noqa: BLE001 - a job that raised outside the episode is recorded from its log
        return None


def _settle(watch: Watch, ending: Ending, since_s: float) -> dict[str, Any]:
    """The job's summary: its own when it finished its episode, else the ``failed`` record written for it
    (which keeps the partial record the job wrote on SIGTERM)."""
    plan, paths = watch.plan, watch.job.paths
    summary = _own_summary(watch)
    if summary is None or (ending.reason is not None and summary.get("status") == "failed"):
        reason = ending.reason or f"the job ended {ending.state} without a result"
        summary = record_killed(plan, ending.state, reason, log_tail([Path(paths.stderr), Path(paths.stdout)]), since_s)
        print(f"[job {plan.num}] failed: {reason}", file=sys.stderr, flush=True)
    state = {"skipped": "skipped", "failed": "failed"}.get(str(summary.get("status")), "done")
    print(f"[job {plan.num}] {state}; {sweep_progress.progress_line(plan.context.sweep_dir)}", flush=True)
    return summary
