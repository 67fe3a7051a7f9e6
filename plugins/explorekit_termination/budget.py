"""``time_budget``: a bound on simulated time, so that every run ends."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from explorekit.protocols import DecisionState
from explorekit.validation import check_choice, check_range


class TimeBudget:
    """Triggers once simulated time reaches ``budget_s``."""

    name: ClassVar[str] = "time_budget"
    always_on: ClassVar[bool] = True

    @dataclass
    class Config:
        budget_s: float = 20000.0
        mode: str = "stop"

        def __post_init__(self) -> None:
            check_range("termination.time_budget.budget_s", self.budget_s, low=0.0, low_open=True)
            check_choice("termination.time_budget.mode", self.mode, ["stop", "record"])

    def __init__(self, config: TimeBudget.Config) -> None:
        self.config = config

    def check(self, state: DecisionState) -> bool:
        return state.time_s >= self.config.budget_s
