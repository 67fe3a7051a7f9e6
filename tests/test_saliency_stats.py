"""The per-episode saliency-structure summary and its report table."""

from __future__ import annotations

import pytest

from explorekit.experiments.comparison import RunRow
from explorekit.experiments.report import saliency_markdown
from explorekit.nn.saliency_stats import summarise_saliency


def _decision(coverage: float, areas: int | None, fractions: list[float], all_zero: bool, frontiers: int, distinct: int) -> dict:
    return {"coverage": coverage, "frontiers": frontiers, "saliency_areas": areas, "saliency_area_fractions": fractions,
            "saliency_all_zero": all_zero, "saliency_distinct_values": distinct}


def test_summary_counts_only_decisions_below_the_coverage_bound() -> None:
    records = [
        _decision(0.1, 2, [0.05, 0.2], False, 3, 2),
        _decision(0.5, 0, [], True, 2, 1),
        _decision(0.8, 3, [0.01, 0.02, 0.03], False, 1, 1),  # one frontier: not counted for distinct S
        _decision(0.95, 5, [0.5] * 5, False, 4, 4),  # above 90 %: left out
    ]
    summary = summarise_saliency(records)
    assert summary == {"decisions": 3.0, "multi_area_share": pytest.approx(2 / 3), "all_zero_share": pytest.approx(1 / 3),
                       "median_area_fraction": pytest.approx(0.03), "distinct_s_share": pytest.approx(0.5)}
    assert summarise_saliency([_decision(0.3, None, [], False, 2, 0)]) == {}


def test_report_table_lists_configurations_with_saliency_only() -> None:
    rows = [RunRow("a", "kth_1", "NF+S(-2)", seed, "frontiers_exhausted", {}, saliency={
                "decisions": 10.0, "multi_area_share": share, "all_zero_share": 0.0, "median_area_fraction": 0.04,
                "distinct_s_share": 0.7}) for seed, share in ((0, 0.5), (1, 0.7))]
    rows.append(RunRow("b", "kth_1", "NF", 0, "frontiers_exhausted", {}))
    text = saliency_markdown(rows)
    assert "| kth_1 | NF+S(-2) | 2 | 10 | 60% | 0% | 4.0% | 70% |" in text
    assert "| kth_1 | NF |" not in text
