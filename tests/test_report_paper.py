"""Issue 17: the paper's Table I beside ours, the verdicts on its findings and what stopping at T̄ saves.

The report's outputs on real runs are tested in test_experiments.py; here, the pieces that decide
what those outputs say, on numbers small enough to check by hand.
"""

import numpy as np
import pytest

from explorekit.experiments.comparison import (
    CANNOT_TELL,
    COLUMNS,
    CONTRADICTS,
    FINDINGS,
    PAPER_TABLE,
    REPRODUCES,
    Comparison,
    ReportError,
    RunRow,
    build_table,
    cell_verdict,
    combine,
    judge_findings,
    load_paper_table,
    paper_change,
    paper_coverage_at,
    parse_label,
    termination_savings,
)

PAPER_CONFIGURATIONS = ["NF", "NF+S(1)", "NF+S(2)", "NF+S(4)", "NF+S(-2)", "IG", "IG+S(1)", "IG+S(2)", "IG+S(4)",
                        "IG*", "IG*+S(2)", "IG*+S(4)"]


def test_the_transcribed_table_i_has_every_cell_of_the_paper():
    paper = load_paper_table()
    assert set(paper) == {(env, lab, column) for env in ("e1", "e2", "e3") for lab in PAPER_CONFIGURATIONS
                          for column in COLUMNS}
    blank = sorted((env, lab) for (env, lab, column), cell in paper.items() if cell.mean is None)
    assert blank == sorted((env, lab) for env in ("e1", "e2", "e3") for lab in ("NF", "IG", "IG*"))  # T̄ printed "-"
    # Cells read off the paper's LaTeX: one per environment, the two it prints oddly, and a T̄.
    assert (paper[("e1", "NF+S(-2)", "A_99")].mean, paper[("e1", "NF+S(-2)", "A_99")].std) == (1282.40, 226.39)
    assert (paper[("e2", "NF+S(4)", "A_90")].mean, paper[("e2", "NF+S(4)", "A_90")].std) == (511.40, 93.65)
    assert (paper[("e3", "IG", "A_90")].mean, paper[("e3", "IG", "A_90")].std) == (1758.20, 1057.47)
    assert paper[("e2", "IG*+S(4)", "A_30")].mean == 288.56 and paper[("e1", "IG+S(4)", "A_99")].mean == 1774.12
    assert paper[("e2", "NF+S(-2)", "T_bar")].mean == 286.40 and paper[("e2", "NF+S(-2)", "T_bar")].std is None
    assert {cell.source for cell in paper.values()} == {"Table I (tab:results), Sec. IV Experimental Evaluation"}
    assert paper_change(paper, "e3", "NF+S(-2)", "A_99") == pytest.approx((2592.60 - 1853.17) / 1853.17)


def test_a_malformed_paper_table_is_an_error_naming_the_line(tmp_path):
    header = "table,environment,configuration,metric,value,std,source,note\n"
    bad = tmp_path / "paper.csv"
    bad.write_text(header + "I,e1,NF,A_30,289.20,118.98,Table I,\nI,e1,NF,A_31,1,2,Table I,\n")
    with pytest.raises(ReportError, match=r"paper.csv:3: unknown metric 'A_31'"):
        load_paper_table(bad)
    bad.write_text(header + "I,e1,NF,A_30,289,20,118.98,Table I,\n")  # a decimal comma left in
    with pytest.raises(ReportError, match=r"paper.csv:2: 9 fields where the header has 8"):
        load_paper_table(bad)
    bad.write_text(header + "I,e1,NF,A_30,289.2\n")
    with pytest.raises(ReportError, match=r"paper.csv:2: 5 fields where the header has 8"):
        load_paper_table(bad)
    bad.write_text(header + "I,e1,NF,A_30,289.2,n/a,Table I,\n")
    with pytest.raises(ReportError, match=r"paper.csv:2: 'n/a' is not a number"):
        load_paper_table(bad)
    bad.write_text(header + "I,e1,NF,A_30,1,2,Table I,\nI,e1,NF,A_30,1,2,Table I,\n")
    with pytest.raises(ReportError, match=r"paper.csv:3: a second cell for e1/NF/A_30"):
        load_paper_table(bad)
    bad.write_text("environment,configuration,metric,value\n")
    with pytest.raises(ReportError, match="missing column"):
        load_paper_table(bad)
    assert PAPER_TABLE.name == "paper_table1.csv"


def _comparison(diff: float, low: float, high: float, p: float, base_mean: float = 1000.0, column: str = "A_99",
                label: str = "NF+S(-2)", env: str = "kth_50052752") -> Comparison:
    return Comparison(env, label, label.split("+S(")[0], column, diff, low, high, p, 5, 5, base_mean)


def test_a_cell_decides_only_with_its_interval_on_one_side_and_a_small_p():
    assert cell_verdict(_comparison(-100, -180, -20, 0.01), "faster") == REPRODUCES
    assert cell_verdict(_comparison(-100, -180, -20, 0.09), "faster") == CANNOT_TELL  # interval alone is not enough
    assert cell_verdict(_comparison(-100, -180, +20, 0.01), "faster") == CANNOT_TELL
    assert cell_verdict(_comparison(+100, +20, +180, 0.01), "faster") == CONTRADICTS
    # "no gain": a significant speed-up contradicts it; an interval above −5 % of the base mean reproduces it.
    assert cell_verdict(_comparison(-100, -180, -20, 0.01), "no_gain") == CONTRADICTS
    assert cell_verdict(_comparison(+30, -40, +100, 0.4), "no_gain") == REPRODUCES
    assert cell_verdict(_comparison(+30, -60, +100, 0.4), "no_gain") == CANNOT_TELL
    assert combine([REPRODUCES, CANNOT_TELL, REPRODUCES]) == REPRODUCES
    assert combine([REPRODUCES, CONTRADICTS]) == CANNOT_TELL and combine([]) == CANNOT_TELL


def test_every_finding_gets_a_verdict_from_the_cells_it_covers():
    paper = load_paper_table()
    comparisons = [_comparison(-100, -180, -20, 0.01),  # NF+S(-2) on A_99: the first finding
                   _comparison(-100, -180, -20, 0.01, column="A_50"),  # not a column the first finding covers
                   _comparison(+50, +10, +90, 0.02, column="A_30", label="IG+S(4)"),
                   _comparison(-40, -90, +10, 0.3, column="A_50", label="IG+S(2)")]
    judged = {j.finding.claim: j for j in judge_findings(comparisons, paper)}
    assert list(judged) == [f.claim for f in FINDINGS]
    first = judged["NF+S(−2) shortens A_99"]
    assert first.verdict == REPRODUCES and [c.comparison.column for c in first.cells] == ["A_99"]
    assert first.cells[0].paper_change == pytest.approx((2592.60 - 1853.17) / 1853.17)  # kth_50052752 is set against e3
    ig = judged["IG+S(β) is faster early and up to A_90"]
    assert ig.verdict == CONTRADICTS and ig.evidence.comparison.label == "IG+S(4)" and ig.by_env == {"kth_50052752": CONTRADICTS}
    assert judged["IG*+S brings no gain"].verdict == CANNOT_TELL and judged["IG*+S brings no gain"].evidence is None


def test_labels_of_a_beta_sweep_parse_and_others_do_not():
    assert parse_label("NF+S(-0.5)") == ("NF", -0.5) and parse_label("IG*+S(4)") == ("IG*", 4.0)
    assert parse_label("IG") == ("IG", 0.0)
    assert parse_label("NF+S(-2) reuse>0.05") is None and parse_label("custom") is None


def test_the_papers_coverage_at_t_bar_is_read_between_the_levels_around_it():
    paper = load_paper_table()
    times = {x: paper[("e2", "IG*+S(4)", f"A_{x}")].mean for x in (30, 50, 70, 90, 95, 99)}
    cover = paper_coverage_at(510.60, times)  # its A_30 (288.56) is later than its A_50 (126.60)
    assert (cover.low, cover.high) == (0.90, 0.95)
    assert cover.estimate == pytest.approx((90 + 5 * (510.60 - 494.40) / (590.00 - 494.40)) / 100)
    late = paper_coverage_at(2000.0, times)
    assert (late.low, late.high, late.estimate) == (0.99, 1.0, None)
    assert paper_coverage_at(100.0, {30: 200.0, 50: 400.0}).estimate == pytest.approx(0.15)


def test_termination_savings_measure_coverage_unknown_area_and_time_left_at_t_bar():
    t = np.array([0.0, 100.0, 200.0, 300.0])
    c = np.array([0.0, 0.5, 0.9, 1.0])

    def row(seed: int, t_bar: float | None, end: float) -> RunRow:
        return RunRow(f"r{seed}", "kth_50052752", "NF+S(-2)", seed, "frontiers_exhausted",
                      {"A_99": 290.0, "T_bar": t_bar}, t, c, end_s=end, reachable_m2=1000.0)

    table = build_table([row(0, 150.0, 300.0), row(1, 250.0, 500.0), row(2, None, 400.0)])
    (saving,) = termination_savings(table, load_paper_table())
    assert saving.runs == 2
    assert saving.coverage == pytest.approx((0.7 + 0.95) / 2)
    assert saving.unknown_m2 == pytest.approx((300.0 + 50.0) / 2)
    assert saving.saved_s == pytest.approx((150.0 + 250.0) / 2)
    assert saving.saved_share == pytest.approx((0.5 + 0.5) / 2)
    assert saving.before_a99_s == pytest.approx((140.0 + 40.0) / 2)
    # The paper's e3 NF+S(-2): T̄ 1214.0 between its A_90 (1091.6) and A_95 (1273.0), 1378.6 s before its A_99.
    assert saving.paper_t_bar == 1214.0 and saving.paper_saved_s == pytest.approx(2592.6 - 1214.0)
    assert saving.paper_coverage.estimate == pytest.approx((90 + 5 * (1214.0 - 1091.6) / (1273.0 - 1091.6)) / 100)
