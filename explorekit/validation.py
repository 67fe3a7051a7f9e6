"""Range checks for configuration values, with errors that name the key, the value and the range, and the
error of a component whose output breaks its contract."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any


class ConfigError(ValueError):
    """A configuration value outside its allowed range or of the wrong kind; raised before any work starts."""


class ContractViolation(ValueError):
    """A component's output breaks its protocol (``explorekit.protocols``). ``rule`` names the rule
    (such as ``strategy.alpha``); the message says what the component gave. The runner ends the run
    with it, naming the plugin; ``explorekit.testing`` reports it as a ``ConformanceError``."""

    def __init__(self, rule: str, message: str) -> None:
        super().__init__(message)
        self.rule = rule


def check_range(
    key: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    integer: bool = False,
) -> None:
    """Raise ``ConfigError`` unless ``value`` is a finite number in the interval described."""
    lo = "(" if low_open else "["
    hi = ")" if high_open else "]"
    allowed = f"{lo}{low if low is not None else '-inf'}, {high if high is not None else 'inf'}{hi}"
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not float(value).is_integer()):
        raise ConfigError(f"{key}={value!r} must be {kind} in {allowed}")
    if not math.isfinite(value):
        raise ConfigError(f"{key}={value!r} must be finite, in {allowed}")
    too_low = low is not None and (value <= low if low_open else value < low)
    too_high = high is not None and (value >= high if high_open else value > high)
    if too_low or too_high:
        raise ConfigError(f"{key}={value!r} is outside the allowed range {allowed}")


def check_choice(key: str, value: Any, choices: Iterable[str]) -> None:
    """Raise ``ConfigError`` unless ``value`` is one of ``choices``."""
    options = list(choices)
    if value not in options:
        raise ConfigError(f"{key}={value!r} must be one of {', '.join(map(repr, options))}")
