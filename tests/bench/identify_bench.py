"""`dummyarm identify --twin` on the paper's six sizes: accuracy, lift and time at the stop.

Run: python tests/bench/identify_bench.py [SPEED_FRACTION] (default 0.1; the paper's 0.025 takes
about four times longer). Each size runs the CLI's code path (`identify.twin.run_twin`) over the
real wires. The table gives the estimate at the stop against the built lengths, the stop's
reason, the lift and time used against the whole eq. 3 line, the peak grasp force and joint
speed, and the paper's HT estimate (whole line) beside ours.
"""

from __future__ import annotations

import sys
import tempfile
import threading
import time
from pathlib import Path

from dummyarm.capture.record import CaptureConfig
from dummyarm.identify.loop import IdentifyConfig
from dummyarm.reproduce.experiments import EXPERIMENTS
from dummyarm.reproduce.table import paper_rows
from dummyarm.twin.identify import TwinConfig, run_twin


def main() -> None:
    speed = float(sys.argv[1]) if len(sys.argv) > 1 else 0.1
    sys.setswitchinterval(2e-4)  # as the CLI does for the lock-step twin
    paper = {int(r["exp"]): r for r in paper_rows() if r["method"] == "HT"}
    print(f"identify --twin at {speed:g} of joint speed (the paper: 0.025)")
    print(
        f"{'exp':>3} {'l1':>5} {'l2':>5} | {'l1 est':>7} {'err':>5} {'l2 est':>7} {'err':>5} | {'stop':<10} "
        f"{'lift':>5}/{'line':<4} {'time':>6}/{'line':<6} | {'F max':>5} {'v max':>5} | "
        f"{'paper HT':>9} {'wall':>5}"
    )
    errors1, errors2 = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for exp, l1, l2 in EXPERIMENTS:
            icfg = IdentifyConfig(
                speed_fraction=speed, capture=CaptureConfig(write_rrd=False), view_rrd=False
            )
            t0 = time.perf_counter()
            outcome, _ = run_twin(
                TwinConfig(l1, l2, speed_fraction=speed),
                Path(tmp) / f"e{exp}",
                icfg,
                threading.Event(),
                force=True,
            )
            wall = time.perf_counter() - t0
            d = outcome.doc
            est, st, line = d["estimate"] or {}, d["stop"], d["full_line"]
            e1 = (est.get("l1_mm") or float("nan")) - l1
            e2 = (est.get("l2_mm") or float("nan")) - l2
            errors1.append(abs(e1))
            errors2.append(abs(e2))
            p = paper.get(exp, {})
            print(
                f"{exp:>3} {l1:>5.0f} {l2:>5.0f} | {est.get('l1_mm', float('nan')):>7.1f} {e1:>+5.1f} "
                f"{est.get('l2_mm', float('nan')):>7.1f} {e2:>+5.1f} | {st['reason']:<10} "
                f"{st['commanded_lift_deg']:>5.1f}/{line['lift_deg']:<4.0f} "
                f"{st['time_s']:>6.1f}/{line['time_s']:<6.1f} | "
                f"{d['peak_force_n']:>5.1f} {d['peak_joint_speed_share']:>5.2f} | "
                f"{p.get('l_h1_est', '-'):>4}/{p.get('l_h2_est', '-'):<4} {wall:>5.0f}",
                flush=True,
            )
    print(
        f"mean |error|: l_h1 {sum(errors1) / len(errors1):.2f} mm (target <= 3), "
        f"l_h2 {sum(errors2) / len(errors2):.2f} mm (target <= 1)"
    )


if __name__ == "__main__":
    main()
