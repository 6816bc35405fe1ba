"""`unloader reproduce`: Table 1 with our numbers beside the paper's (and their ratio), and the Figure 8 panels.

The paper's numbers (METHOD.md, "Numbers the paper reports") must appear beside ours; ours
are regression-tested per stage (tests/unloading, tests/control).
"""

import pytest

from pipeline.config import default_config
from pipeline.reproduce import TABLE1_COLUMNS, reproduce_paper, table1_cells

#: Stated bounds of ours ÷ paper per Table 1 column on subject01 walk1 (README "Paper comparison").
#: Separation: the cases are defined by it. Unloading and overload: our subject, arms and the stiff
#: bone layer (K2 = 20 K1) shift load faster per degree than the paper's model past Case I; within
#: ×0.5-×3.5. Brace torque: ours is the closed-loop torque against the knee's contact moment, which
#: the paper's free plant does not carry: at least the paper's, within ×5.
RATIO_BOUNDS = {
    "peak_separation_deg": (0.999, 1.001),
    "medial_unloading_bw": (0.5, 3.5),
    "lateral_overloading_bw": (0.5, 3.5),
    "brace_torque_nm_per_kg": (1.0, 5.0),
}


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    return out, reproduce_paper(default_config(), out, n_seeds=16)


def test_reproduce_prints_table1_beside_the_paper_and_writes_figure8(reproduced):
    tmp_path, text = reproduced
    for paper_value in ("/ 0.80", "/ 0.76", "/ 0.25", "/ 1.18", "/ 1.14", "/ 0.36", "27.6 N·m"):
        assert paper_value in text
    assert "16 samples over contact stiffness, arms, axial load and d(t)" in text  # the Monte Carlo ran
    assert "required torque p50" in text and "Unloading per N·m" in text
    assert "NOT the paper's column" in text  # our quasi-static moment change is labelled as a different quantity
    assert (tmp_path / "figure8.png").stat().st_size > 20_000
    assert (tmp_path / "table1.txt").read_text().strip() == text.strip()


def test_table1_ratios_within_the_stated_bounds():
    from pipeline.job import compute_stages, config_for, shipped_spec
    from pipeline.unloading import table1_rows

    spec = shipped_spec("subject01_walk1")
    stages = compute_stages(spec, config_for(spec, default_config())).stages
    cells = table1_cells(table1_rows(stages["unloading"]), stages["control_sweep"], spec.mass)
    checked = 0
    for case, row in cells.items():
        for key in TABLE1_COLUMNS:
            ours, paper, ratio = row[key]
            if paper is None:
                continue
            lo, hi = RATIO_BOUNDS[key]
            assert lo <= ratio <= hi, f"{case} {key}: ours {ours:.3f} / paper {paper} = ×{ratio:.2f}, outside ×{lo}-×{hi}"
            checked += 1
    assert checked == 9  # cases I and II, four columns each, and Case III's separation (its loads are not reported)
