"""`reproduce`'s identify rows: the option and the table (the runs themselves are identify --twin's)."""

from __future__ import annotations

import pytest
from dummyarm.errors import DummyarmError
from dummyarm.reproduce import identify_row
from dummyarm.reproduce.cli import _identify_experiments


def test_the_identify_option_names_experiments_all_or_none():
    assert _identify_experiments("3") == (3,)
    assert _identify_experiments("1,4") == (1, 4)
    assert _identify_experiments("all") == (1, 2, 3, 4, 5, 6)
    assert _identify_experiments("none") == ()
    for bad in ("7", "x", "2,,3"):
        with pytest.raises(DummyarmError, match="--identify"):
            _identify_experiments(bad)


def test_the_table_puts_the_stop_beside_the_whole_line_and_the_paper():
    row = {
        "exp": 3, "l1_mm": 300.0, "l2_mm": 200.0, "l1_est_mm": 298.9, "l2_est_mm": 200.0,
        "stop": "determined", "lift_deg": 86.8, "time_s": 26.5, "full_lift_deg": 90.0,
        "full_time_s": 27.4, "lowered": True, "paper_ht_l1_mm": 312, "paper_ht_l2_mm": 199,
    }  # fmt: skip
    md = identify_row.markdown([row])
    assert "| 3 | 300 | 200 | 298.9 | 200.0 | (312, 199) | determined | 86.8 / 90 | 26.5 / 27.4 |" in md
