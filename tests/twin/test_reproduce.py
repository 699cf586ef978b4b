"""One of Table 1's experiments end to end, and the table files `dummyarm reproduce` writes."""

from __future__ import annotations

import json
import math

import numpy as np
from dummyarm.estimate.metrics import TABLE1_COLUMNS
from dummyarm.reproduce import figures, ls_row, table
from dummyarm.reproduce.experiments import run_experiment


def test_an_experiment_gives_table1_rows_and_the_files(tmp_path):
    result = run_experiment(6, 270.0, 180.0, str(tmp_path / "sessions"), 0.4, seed=0)
    assert [r["method"] for r in result.rows] == ["HT", "LS", "FIT"]
    ht = result.rows[0]
    assert (ht["exp"], ht["l_h1"], ht["l_h2"]) == (6, 270.0, 180.0)
    assert abs(ht["l_h2_est"] - 180.0) <= 2.0 and abs(ht["l_h1_est"] - 270.0) <= 10.0
    rows = [*result.rows, {**result.rows[1], "l_h1_est": math.nan}]  # an undetermined estimate
    table.write_json(rows, tmp_path / "table1.json", {"speed_fraction": 0.4})
    doc = json.loads((tmp_path / "table1.json").read_text())
    assert doc["columns"] == list(TABLE1_COLUMNS)
    assert all(set(r) == set(TABLE1_COLUMNS) for r in doc["rows"])
    assert doc["rows"][-1]["l_h1_est"] is None  # JSON null, not NaN
    assert len(doc["paper"]) == 12
    md = table.markdown(result.rows)
    assert "| 6 | 270 | 180 | HT |" in md and "(297.0)" in md  # the paper's HT l_h1 beside ours
    assert "(174.0)" in md and "n/d" not in md
    # The LS row's path features, beside the paper's LS (docs/reproduction.md): LS on the lift alone
    # with the true l_h2 finds the humerus; the chain through LS's own l_h2 is what is sensitive.
    p = result.paths
    f = ls_row.features(*(np.asarray(p[k]) for k in ("x_mm", "z_mm", "psi_rad", "truth_q1_rad")), 180.0)
    assert abs(f.l1_lift_true_l2_mm - 270.0) < 2.0
    assert 80.0 < f.lift_at_psi_deg < 100.0 and 20.0 < f.lift_span_deg < 45.0 and f.dl1_dl2 < -1.5
    ls_md = ls_row.markdown({6: p}, result.rows, table.paper_rows())
    assert "| 6 | 270 / 180 |" in ls_md and "(268.9)" in ls_md and "(198.3)" in ls_md
    figures.fig4(result.paths, tmp_path / "fig4.png")
    figures.fig5(result.paths, tmp_path / "fig5.png")
    figures.fig6([(6, 270.0, 180.0, result.paths)], tmp_path / "fig6.png")
    figures.rerun_recording([(6, 270.0, 180.0, result.paths)], tmp_path / "r.rrd")
    for name in ("fig4", "fig5", "fig6"):
        assert (tmp_path / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert b"<svg" in (tmp_path / f"{name}.svg").read_bytes()[:1000]
    assert (tmp_path / "r.rrd").stat().st_size > 1000
