"""explorekit's benchmarks (``make bench``; see README.md here). ``run_suite`` is what each suite's fresh process runs."""

from __future__ import annotations

import importlib
from typing import Any


def run_suite(name: str) -> dict[str, Any]:
    """The measurements of suite ``benchmarks.<name>`` (its ``run()``), taken in the calling process."""
    return importlib.import_module(f"benchmarks.{name}").run()
