"""The scheduler's SIGTERM inside a job: end the episode ``failed``, with what it has, instead of ignoring it.

SLURM sends SIGTERM when it cancels a job, when the job's time limit is reached and on preemption, then
SIGKILL ``KillWait`` seconds later. submitit ignores SIGTERM, so without this the job works on until it is
killed and leaves nothing. While ``sigterm_ends_the_job`` is active, SIGTERM only sets a flag (a handler
that raised could interrupt compiled code mid-call); the observer it yields raises ``TerminatedByScheduler``
at the episode's next decision, the runner ends the episode ``failed`` with that reason and writes the
partial curve, and the job returns. submitit's SIGUSR2 handler, which checkpoints and requeues, is left as
it is.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import TYPE_CHECKING

from explorekit.hookspecs import hookimpl

if TYPE_CHECKING:
    from explorekit.results import DecisionRecord

REASON = "terminated by the scheduler"


class TerminatedByScheduler(RuntimeError):
    """The job received SIGTERM: the scheduler is ending it."""


class SigtermStop:
    """A per-run observer that ends the episode at its next decision once SIGTERM was received."""

    def __init__(self) -> None:
        self.received = False

    def on_sigterm(self, signum: int, frame: FrameType | None) -> None:
        self.received = True

    @hookimpl
    def explorekit_decision(self, record: DecisionRecord) -> None:
        if self.received:
            raise TerminatedByScheduler(REASON)


@contextmanager
def sigterm_ends_the_job() -> Iterator[SigtermStop]:
    """Within the block, SIGTERM marks the yielded observer, which stops the episode it observes; the
    previous handler is restored afterwards. Outside the main thread, where Python cannot set signal
    handlers, the observer never fires."""
    stop = SigtermStop()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    previous = signal.signal(signal.SIGTERM, stop.on_sigterm)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGTERM, previous)
