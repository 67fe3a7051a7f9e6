"""How much structure an episode's saliency maps had: the figures that say whether S(f) can tell frontiers apart.

The paper's +S(β) term only acts when a saliency map splits the known map into several areas of
different value. ``summarise_saliency`` reads the per-decision fields of ``DecisionRecord`` over the
decisions taken below ``before_coverage`` (late decisions reuse the last not-explored map) and gives:

- ``decisions``: how many decisions were counted;
- ``multi_area_share``: the share with two or more saliency areas;
- ``all_zero_share``: the share whose CAM was zero everywhere;
- ``median_area_fraction``: the median share of the known cells covered by one area;
- ``distinct_s_share``: among decisions with two or more frontiers, the share whose frontiers got at
  least two different S(f).

It returns ``{}`` for an episode without a saliency provider.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

SUMMARY_KEYS: tuple[str, ...] = ("decisions", "multi_area_share", "all_zero_share", "median_area_fraction", "distinct_s_share")
DEFAULT_BEFORE_COVERAGE = 0.9


def summarise_saliency(records: Iterable[Any], before_coverage: float = DEFAULT_BEFORE_COVERAGE) -> dict[str, float]:
    """The saliency-structure summary of an episode's decisions (``DecisionRecord`` objects or their JSON dicts)."""
    rows = [_fields(r) for r in records]
    rows = [r for r in rows if r["saliency_areas"] is not None and r["coverage"] < before_coverage]
    if not rows:
        return {}
    fractions = [f for r in rows for f in r["saliency_area_fractions"]]
    several = [r for r in rows if r["frontiers"] >= 2]
    return {
        "decisions": float(len(rows)),
        "multi_area_share": float(np.mean([r["saliency_areas"] >= 2 for r in rows])),
        "all_zero_share": float(np.mean([bool(r["saliency_all_zero"]) for r in rows])),
        "median_area_fraction": float(np.median(fractions)) if fractions else 0.0,
        "distinct_s_share": float(np.mean([(r["saliency_distinct_values"] or 0) >= 2 for r in several])) if several else 0.0,
    }


def _fields(record: Any) -> Mapping[str, Any]:
    return record if isinstance(record, Mapping) else vars(record)
