"""Table 1 of the twin beside the paper's: table1.json (paper_table1.json's columns) and table1.md."""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path
from typing import Any

from dummyarm.estimate.metrics import TABLE1_COLUMNS

PAPER_TABLE = resources.files(__package__).joinpath("paper_table1.json")


def paper_rows() -> list[dict[str, Any]]:
    return json.loads(PAPER_TABLE.read_text(encoding="utf-8"))["rows"]


def _num(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None  # JSON has no NaN: an estimate that was not determined
    return v


def write_json(rows: list[dict[str, Any]], path: Path, extra: dict[str, Any]) -> None:
    doc = {
        "columns": list(TABLE1_COLUMNS),
        "units": "lengths mm, joint RMSE rad, Cartesian RMSE mm",
        "rows": [{c: _num(r[c]) for c in TABLE1_COLUMNS} for r in rows],
        "paper": paper_rows(),
        **extra,
    }
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, indent=1), encoding="utf-8")
    tmp.replace(path)


def _f(v: Any, nd: int) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/d"
    return f"{v:.{nd}f}" if nd >= 0 else f"{v:.2e}"


def markdown(rows: list[dict[str, Any]]) -> str:
    """Per experiment and method: ours, then the paper's (HT and LS; the joint fit is ours only)."""
    paper = {(int(r["exp"]), r["method"]): r for r in paper_rows()}
    head = (
        "| exp | l_h1 | l_h2 | method | l_h1 est (paper) | l_h2 est (paper) | mu q1 rad (paper) | "
        "mu q2 rad (paper) | mu elbow mm (paper) | shoulder mm (paper) |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        p = paper.get((int(r["exp"]), r["method"]), {})

        def both(key: str, nd: int, r: dict[str, Any] = r, p: dict[str, Any] = p) -> str:
            return f"{_f(r[key], nd)} ({_f(p.get(key), nd)})" if p else _f(r[key], nd)

        lines.append(
            f"| {r['exp']} | {r['l_h1']:g} | {r['l_h2']:g} | {r['method']} | {both('l_h1_est', 1)} | "
            f"{both('l_h2_est', 1)} | {both('mu_q1', -1)} | {both('mu_q2', -1)} | {both('mu_elbow', 2)} | "
            f"{both('mu_shoulder', 2)} |"
        )
    return head + "\n".join(lines) + "\n"


def summary(rows: list[dict[str, Any]]) -> str:
    """Mean signed length errors per method, ours and the paper's: where the LS bias shows."""
    out = ["| method | mean l_h1 error mm (paper) | mean l_h2 error mm (paper) |", "|---|---|---|"]
    paper = paper_rows()
    for method in ("HT", "LS", "FIT"):
        ours = [r for r in rows if r["method"] == method]
        theirs = [r for r in paper if r["method"] == method]

        def mean_err(rs: list[dict[str, Any]], est: str, true: str) -> float:
            vals = [r[est] - r[true] for r in rs if r[est] is not None and math.isfinite(r[est])]
            return sum(vals) / len(vals) if vals else float("nan")

        o1, o2 = mean_err(ours, "l_h1_est", "l_h1"), mean_err(ours, "l_h2_est", "l_h2")
        if theirs:
            p1, p2 = mean_err(theirs, "l_h1_est", "l_h1"), mean_err(theirs, "l_h2_est", "l_h2")
            out.append(f"| {method} | {o1:+.1f} ({p1:+.1f}) | {o2:+.1f} ({p2:+.1f}) |")
        else:
            out.append(f"| {method} | {o1:+.1f} | {o2:+.1f} |")
    return "\n".join(out) + "\n"
