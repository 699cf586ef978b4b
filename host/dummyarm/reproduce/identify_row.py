"""`reproduce`'s "identify" rows: `dummyarm identify --twin` on the paper's sizes, beside Table 1.

The paper lifts along the whole eq. 3 line and estimates afterwards; identify (its default, the
active motion) stops the lift once l_h1's interval and the shoulder's are within +-5 mm. Each row
gives its estimate at the stop, the stop's reason, the forearm's commanded turn and the time it
used against what the whole eq. 3 line takes at the same speed, and the paper's HT estimate for
that size. It runs at the paper's 2.5 % of joint speed, as the paper's robot did.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

from dummyarm.reproduce.experiments import EXPERIMENTS
from dummyarm.reproduce.table import paper_rows
from dummyarm.robot.lbr_application import SPEED_FRACTION

IDENTIFY_SPEED_FRACTION = SPEED_FRACTION  # the paper's 2.5 %, as the robot application runs it
DEFAULT_EXPERIMENTS = (3,)  # 300/200 mm; `--identify all` runs the six


def run(
    out_dir: Path, experiments: tuple[int, ...], speed_fraction: float = IDENTIFY_SPEED_FRACTION
) -> list[dict[str, Any]]:
    """Run identify on the twin for `experiments` (numbers 1..6); the rows, also in identify.json."""
    from dummyarm import params as hw
    from dummyarm.capture.record import CaptureConfig
    from dummyarm.identify.limits import StopRules
    from dummyarm.identify.loop import IdentifyConfig
    from dummyarm.twin.identify import TwinConfig, run_twin

    lengths = {exp: (l1, l2) for exp, l1, l2 in EXPERIMENTS}
    paper = {int(r["exp"]): r for r in paper_rows() if r["method"] == "HT"}
    rows = []
    for exp in experiments:
        l1, l2 = lengths[exp]
        icfg = IdentifyConfig(
            rules=StopRules.for_arm(hw.load()),
            speed_fraction=speed_fraction,
            capture=CaptureConfig(write_rrd=False),
            view_rrd=False,
        )
        outcome, _ = run_twin(
            TwinConfig(l1, l2, speed_fraction=speed_fraction),
            out_dir / f"identify_exp{exp}",
            icfg,
            threading.Event(),
            force=True,
        )
        d = outcome.doc
        est = d["estimate"] or {}
        rows.append(
            {
                "exp": exp,
                "l1_mm": l1,
                "l2_mm": l2,
                "l1_est_mm": est.get("l1_mm"),
                "l2_est_mm": est.get("l2_mm"),
                "stop": d["stop"]["reason"],
                "lift_deg": d["stop"]["commanded_lift_deg"],
                "time_s": d["stop"]["time_s"],
                "full_lift_deg": d["full_line"]["lift_deg"],
                "full_time_s": d["full_line"]["time_s"],
                "lowered": d["lowered"],
                "paper_ht_l1_mm": paper.get(exp, {}).get("l_h1_est"),
                "paper_ht_l2_mm": paper.get(exp, {}).get("l_h2_est"),
            }
        )
    (out_dir / "identify.json").write_text(
        json.dumps({"speed_fraction": speed_fraction, "rows": rows}, indent=1), encoding="utf-8"
    )
    return rows


def markdown(rows: list[dict[str, Any]]) -> str:
    def f(v: Any, nd: int = 1) -> str:
        return "-" if v is None else f"{v:.{nd}f}"

    lines = [
        "| exp | l_h1 | l_h2 | identify l_h1 | identify l_h2 | (paper HT, whole line) | stop "
        "| forearm turn commanded / line (deg) | time / line at the same speed (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['exp']} | {r['l1_mm']:g} | {r['l2_mm']:g} | {f(r['l1_est_mm'])} | {f(r['l2_est_mm'])} | "
            f"({f(r['paper_ht_l1_mm'], 0)}, {f(r['paper_ht_l2_mm'], 0)}) | {r['stop']} | "
            f"{f(r['lift_deg'])} / {f(r['full_lift_deg'], 0)} | {f(r['time_s'])} / {f(r['full_time_s'])} |"
        )
    return "\n".join(lines) + "\n"
