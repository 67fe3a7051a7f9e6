"""``frontiers_exhausted``: no reachable frontier is left, the classic end of frontier exploration."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from explorekit.protocols import DecisionState
from explorekit.validation import check_choice


class FrontiersExhausted:
    """Triggers when the current map has no reachable, non-blacklisted frontier."""

    name: ClassVar[str] = "frontiers_exhausted"
    always_on: ClassVar[bool] = True

    @dataclass
    class Config:
        mode: str = "stop"

        def __post_init__(self) -> None:
            check_choice("termination.frontiers_exhausted.mode", self.mode, ["stop"])

    def __init__(self, config: FrontiersExhausted.Config) -> None:
        self.config = config

    def check(self, state: DecisionState) -> bool:
        return not state.frontiers
