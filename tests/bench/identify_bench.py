"""`dummyarm identify --twin`: the paper's eq. 3 line against the active motion, side by side.

Run: python tests/bench/identify_bench.py [--sizes N] [--seeds N] [--speed F] [--no-patient]
(defaults: the paper's six sizes, 20 seeded arms, the paper's 2.5 % of joint speed, the resisting
patient). `--sizes 1 --seeds 0 --no-patient` is the quick run. Each arm runs both motions over the
real wires (`twin.identify.run_twin`, the CLI's code path: FRI over UDP, the dummy on a pty).

Per run: the stop and its time (robot clock) against the whole eq. 3 line's at the same speed,
the humerus elevation (the dummy's highest shoulder flexion, ground truth), the forearm's turn at
the stop, the commanded joints' travel (lift and lowering), the peak grasp force, |error| of
l_h1, l_h2 and the shoulder against the built arm, and whether "determined" was false (the flag
true with an error over its target). The paper's Table 1 (HT and LS, whole line) beside.

Seeded arms: lengths drawn inside params.toml's ranges, the bench's sensor noise seeded. Not
varied here: grasp slip, pot errors and backlash. The closed-loop twin's grasp is a weld (no
slip), and pot errors and backlash only change the dummy's recorded ground truth, which neither
motion reads (their effect on that truth is `reproduce`'s and `estimate_trust.py`'s).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from dummyarm import params as hw
from dummyarm.capture.record import CaptureConfig
from dummyarm.identify.limits import StopRules
from dummyarm.identify.loop import IdentifyConfig
from dummyarm.reproduce.experiments import EXPERIMENTS
from dummyarm.reproduce.table import paper_rows
from dummyarm.twin.bench import BenchOptions
from dummyarm.twin.identify import TwinConfig, run_twin
from dummyarm.twin.patient import ActivePatient

MOTIONS = ("paper", "active")
nan_ = float("nan")
HEADER = (
    f"{'arm':<12} {'motion':<6} | {'stop':<10} {'time':>6} {'line':>6} {'%':>4} | {'elev':>5} {'turn':>5} "
    f"{'travel':>6} {'F max':>5} | {'|e l1|':>6} {'|e l2|':>6} {'|e sh|':>6} {'false':>5} | {'wall':>5}"
)


def run_one(l1: float, l2: float, motion: str, speed: float, seed: int, patient: Any, tmp: Path) -> dict:
    params = hw.load()
    icfg = IdentifyConfig(
        rules=StopRules.for_arm(params),
        speed_fraction=speed,
        capture=CaptureConfig(params=params, write_rrd=False),
        view_rrd=False,
        motion=motion,
    )
    cfg = TwinConfig(l1, l2, bench=BenchOptions(seed=seed), speed_fraction=speed, patient=patient)
    t0 = time.perf_counter()
    outcome, truth = run_twin(
        cfg, tmp / f"{motion}_{l1:.0f}_{l2:.0f}_{seed}", icfg, threading.Event(), force=True
    )
    wall = time.perf_counter() - t0
    d, est = outcome.doc, outcome.doc["estimate"] or {}
    nan = float("nan")
    e1 = abs((est.get("l1_mm") or nan) - l1)
    e2 = abs((est.get("l2_mm") or nan) - l2)
    esh = math.hypot(
        (est.get("shoulder_x_mm") or nan) - truth["shoulder_x_mm"],
        (est.get("shoulder_z_mm") or nan) - truth["shoulder_z_mm"],
    )
    rules = d["rules"]
    wrong = not (
        e1 <= rules["target_mm"] and e2 <= rules["l2_target_mm"] and esh <= rules["shoulder_target_mm"]
    )
    return {
        "reason": d["stop"]["reason"],
        "time_s": d["stop"]["time_s"],
        "line_s": d["full_line"]["time_s"],
        "elevation_deg": truth["shoulder_flexion_max_deg"],
        "turn_deg": d["stop"]["measured_forearm_turn_deg"],
        "travel_deg": d["motion"]["joint_travel_deg"],
        "peak_force_n": d["peak_force_n"],
        "excursions": len(d["force_excursions"]),
        "e1": e1,
        "e2": e2,
        "esh": esh,
        "false_determined": bool(d["determined"] and wrong),
        "detail": d["stop"]["detail"],
        "lowered": d["lowered"],
        "wall_s": wall,
    }


def _row(name: str, motion: str, r: dict) -> str:
    share = 100.0 * r["time_s"] / r["line_s"] if r["time_s"] and r["line_s"] else nan_
    t, line, turn = r["time_s"] or nan_, r["line_s"] or nan_, r["turn_deg"] or nan_
    return (
        f"{name:<12} {motion:<6} | {r['reason'] or '-':<10} {t:>6.1f} {line:>6.1f} {share:>4.0f} | "
        f"{r['elevation_deg']:>5.1f} {turn:>5.1f} {r['travel_deg'] or nan_:>6.0f} "
        f"{r['peak_force_n']:>5.1f} | {r['e1']:>6.2f} {r['e2']:>6.2f} {r['esh']:>6.2f} "
        f"{'YES' if r['false_determined'] else 'no':>5} | {r['wall_s']:>5.0f}"
    )


def _means(rows: list[dict], motion: str) -> str:
    mine = [r for r in rows if r["motion"] == motion]
    if not mine:
        return ""
    m = {k: float(np.nanmean([r[k] for r in mine])) for k in ("e1", "e2", "esh", "peak_force_n")}
    share = [r["time_s"] / r["line_s"] for r in mine if r["time_s"] and r["line_s"]]
    return (
        f"{motion:<6} mean |error| l_h1 {m['e1']:.2f} mm, l_h2 {m['e2']:.2f} mm, shoulder {m['esh']:.2f} mm; "
        f"peak force {max(r['peak_force_n'] for r in mine):.1f} N; "
        f"time to the stop {100 * max(share):.0f} % of the line at most; "
        f"stops {sorted({r['reason'] for r in mine})}; "
        f"false determined {sum(r['false_determined'] for r in mine)}; "
        f"force excursions {sum(r['excursions'] for r in mine)}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, default=len(EXPERIMENTS), help="the first N of the paper's six")
    ap.add_argument("--seeds", type=int, default=20, help="seeded arms")
    ap.add_argument("--speed", type=float, default=0.025, help="share of joint speed (the paper's 0.025)")
    ap.add_argument("--no-patient", action="store_true")
    args = ap.parse_args()
    sys.setswitchinterval(2e-4)  # as the CLI does for the lock-step twin
    paper = {(int(r["exp"]), r["method"]): r for r in paper_rows()}
    params = hw.load()
    rng = np.random.default_rng(2021)
    seeded = [
        (float(rng.uniform(*params.l1_range_mm)), float(rng.uniform(*params.l2_range_mm)), s)
        for s in range(1, args.seeds + 1)
    ]
    print(f"identify --twin at {args.speed:g} of joint speed (the paper: 0.025); times on the robot clock")
    print(HEADER)
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        arms = [(f"exp {e} {l1:.0f}/{l2:.0f}", l1, l2, 0, e) for e, l1, l2 in EXPERIMENTS[: args.sizes]]
        arms += [(f"seed {s} {l1:.0f}/{l2:.0f}", l1, l2, s, None) for l1, l2, s in seeded]
        for name, l1, l2, seed, exp in arms:
            for motion in MOTIONS:
                r = run_one(l1, l2, motion, args.speed, seed, None, Path(tmp))
                rows.append({**r, "motion": motion})
                print(_row(name, motion, r), flush=True)
            if exp is not None:
                ht, ls = paper[(exp, "HT")], paper[(exp, "LS")]
                print(
                    f"{'':<12} paper  | Table 1, whole line: HT l_h1 {ht['l_h1_est']} l_h2 "
                    f"{ht['l_h2_est']} (shoulder RMSE {ht['mu_shoulder']:.1f} mm); LS l_h1 {ls['l_h1_est']} "
                    f"l_h2 {ls['l_h2_est']} (shoulder {ls['mu_shoulder']:.1f} mm)",
                    flush=True,
                )
        if not args.no_patient:
            for motion in MOTIONS:
                r = run_one(300.0, 200.0, motion, args.speed, 0, ActivePatient("resist", 15.0), Path(tmp))
                print(_row("resist:15", motion, r), flush=True)
                print(f"{'':<12} {motion:<6} | {r['detail']}", flush=True)
    for motion in MOTIONS:
        print(_means(rows, motion))


if __name__ == "__main__":
    main()
