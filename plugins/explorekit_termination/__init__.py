"""Built-in termination criteria: when exploration may end, and when it is recorded as done."""

from __future__ import annotations

from explorekit.hookspecs import hookimpl
from explorekit_termination.budget import TimeBudget
from explorekit_termination.cnn import CnnTermination
from explorekit_termination.exhausted import FrontiersExhausted


@hookimpl
def explorekit_register_termination_criteria() -> list[type]:
    return [FrontiersExhausted, TimeBudget, CnnTermination]
