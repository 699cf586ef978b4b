"""What budget the grasp ring's cross pin justifies: `dummyarm identify --twin` with each ring.

Run: python tests/bench/ring_lock_bench.py [--sizes 300/200,270/180,330/200] [--speed F]
[--margin-mm M] [--creep-mm C] [--rings 0,4] (defaults: three of the paper's sizes, the paper's
2.5 % of joint speed, a 0.3 mm margin over the lock's play, a set-screw ring creeping 2 mm, all
five rows). Each run is the CLI as the README gives it (`dummyarm identify --twin ...` with this
venv's Python, a subprocess, FRI over UDP, the dummy on a pty), one at a time, so a row's wall
time is its own.

Per size, five rings and budgets side by side:
- set screw, holding (the twin's default ring), at the default 2.5 mm budget;
- set screw creeping C mm towards the hand over the lift (`--ring-slip-mm`), at 2.5 mm;
- cross pin (`--ring pin`: free within params.toml [ring] lock_play_mm each way), at 2.5 mm;
- cross pin at the budget it is meant to justify: the lock's play plus the margin;
- the same, the ring fitted pushed towards the hand against its pin (`--ring pin-pushed`).
Per run: the stop and when it came (robot clock, and its share of the whole eq. 3 line), l_h1
and l_h2 with their 95 % half-widths, |error| against the built arm, whether a "determined" is
false (flagged with an error above the 5 mm target), and the ring's farthest movement (truth).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from dummyarm import params as hw
from dummyarm.estimate.faults import DEFAULT_GRASP_SLIP_MM

CLI = [sys.executable, "-m", "dummyarm.cli"]  # the venv's dummyarm, as .venv/bin/dummyarm runs it
TARGET_MM = 5.0  # identify's default --target-mm: a "determined" l_h1 further off than this is false
HEADER = (
    f"{'size':<8} {'ring':<16} {'budget':>6} | {'stop':<10} {'time s':>6} {'% line':>6} | "
    f"{'l_h1':>6} {'±':>4} {'|e|':>4} {'l_h2':>6} {'±':>4} {'|e|':>4} {'false':>5} | "
    f"{'ring mm':>7} {'wall':>5}"
)


def run(l1: float, l2: float, speed: float, extra: list[str], out: Path) -> dict:
    cmd = [*CLI, "identify", "--twin", "--l1", f"{l1:g}", "--l2", f"{l2:g}", "--out", str(out)]
    t0 = time.perf_counter()
    done = subprocess.run(
        [*cmd, "--no-rrd", "--speed-fraction", f"{speed:g}", *extra], capture_output=True, text=True
    )
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd + extra)} failed: {done.stderr.strip().splitlines()[-1]}")
    doc = json.loads((out / "identify.json").read_text())
    truth = json.loads((out / "truth.json").read_text())
    est, stop = doc["estimate"], doc["stop"]
    e1, e2 = abs(est["l1_mm"] - l1), abs(est["l2_mm"] - l2)

    def half(key: str) -> float:  # nan where the path did not bound it (a stop before the elbow lifted)
        lo, hi = est[key]
        return math.nan if lo is None or hi is None else (hi - lo) / 2

    return {
        "stop": stop["reason"],
        "time_s": stop["time_s"],
        "share": stop["time_s"] / doc["full_line"]["time_s"],
        "l1": est["l1_mm"],
        "h1": half("l1_ci95_mm"),
        "e1": e1,
        "l2": est["l2_mm"],
        "h2": half("l2_ci95_mm"),
        "e2": e2,
        "false": est["l1_determined"] and e1 > TARGET_MM,
        "ring_mm": truth["grasp_slip_max_mm"],
        "wall_s": wall,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="300/200,270/180,330/200")
    ap.add_argument("--speed", type=float, default=0.025)
    ap.add_argument("--margin-mm", type=float, default=0.3)
    ap.add_argument("--creep-mm", type=float, default=2.0)
    ap.add_argument("--rings", help="which of the five rows to run, e.g. 0,4 (default: all)")
    args = ap.parse_args()
    play = float(hw.load().ring["lock_play_mm"])
    pinned_budget = play + args.margin_mm
    d = f"{DEFAULT_GRASP_SLIP_MM:g}"
    rings = (
        ("set screw", d, []),
        (f"set screw {args.creep_mm:g} mm", d, ["--ring-slip-mm", f"{args.creep_mm:g}"]),
        ("pin", d, ["--ring", "pin"]),
        ("pin", f"{pinned_budget:g}", ["--ring", "pin", "--grasp-slip-mm", f"{pinned_budget:g}"]),
        (
            "pin, pushed",
            f"{pinned_budget:g}",
            ["--ring", "pin-pushed", "--grasp-slip-mm", f"{pinned_budget:g}"],
        ),
    )
    print(f"lock play {play:g} mm each way, margin {args.margin_mm:g} mm, speed {100 * args.speed:g} %")
    print(HEADER)
    with tempfile.TemporaryDirectory(prefix="ring-bench-") as tmp:
        for size in args.sizes.split(","):
            l1, l2 = (float(v) for v in size.split("/"))
            for i, (ring, budget, extra) in enumerate(rings):
                if args.rings and str(i) not in args.rings.split(","):
                    continue
                r = run(l1, l2, args.speed, extra, Path(tmp) / f"{size.replace('/', '_')}_{i}")
                print(
                    f"{size:<8} {ring:<16} {budget:>6} | {r['stop']:<10} {r['time_s']:6.1f} "
                    f"{100 * r['share']:5.0f}% | {r['l1']:6.1f} {r['h1']:4.1f} {r['e1']:4.1f} "
                    f"{r['l2']:6.1f} {r['h2']:4.1f} {r['e2']:4.1f} {'yes' if r['false'] else 'no':>5} | "
                    f"{r['ring_mm']:7.2f} {r['wall_s']:5.0f}",
                    flush=True,
                )


if __name__ == "__main__":
    sys.exit(main())
