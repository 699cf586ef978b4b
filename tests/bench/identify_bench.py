"""`dummyarm identify --twin`: the paper's eq. 3 line against the active motion, side by side.

Run: python tests/bench/identify_bench.py [--sizes N] [--seeds N] [--skip-seeds N] [--speed F]
[--no-patient] [--motions paper,active] [--jobs 2] (defaults: the paper's six sizes, 20 seeded
arms, the paper's 2.5 % of joint speed, the resisting patient, both motions, one run at a
time). `--sizes 1 --seeds 0 --no-patient` is the quick run. Each arm runs both motions over the real wires
(`twin.identify.run_twin`, the CLI's code path: FRI over UDP, the dummy on a pty); the lock-step
twin runs on the robot's clock, so a run takes its simulated time or longer in wall time, and
`--jobs 2` runs two at once (each in its own process), no more on a 2-core machine.

Per run: the stop and its time (robot clock) against the whole eq. 3 line's at the same speed,
the humerus elevation (the dummy's highest shoulder flexion, ground truth), the forearm's turn at
the stop, the commanded joints' travel (lift and lowering), the peak grasp force, the robot's
measured joints' peak speed over the limit while lifting and from the stop to rest, |error| of
l_h1, l_h2 and the shoulder against the built arm, and whether "determined" was false (the flag
true with an error over its target). The paper's Table 1 (HT and LS, whole line) beside.

Seeded arms: lengths drawn inside params.toml's ranges, the bench's sensor noise seeded, and
each with the ring slipping along the forearm by up to the default slip budget (±2.5 mm, growing
with the lift: `twin.ring.GraspSlip`), pot gain errors up to 2 %, offsets up to 5 counts and
backlash up to 1° (these three change the dummy's recorded ground truth only, which neither
motion reads; the errors here are against the built arm); every fifth seeded arm is an active
patient resisting with 10-20 N m, which must stop on force and say so.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from dummyarm import params as hw
from dummyarm.capture.record import CaptureConfig
from dummyarm.errors import DummyarmError
from dummyarm.identify.limits import StopRules
from dummyarm.identify.loop import IdentifyConfig
from dummyarm.reproduce.experiments import EXPERIMENTS
from dummyarm.reproduce.table import paper_rows
from dummyarm.twin.bench import BenchOptions
from dummyarm.twin.identify import TwinConfig, run_twin
from dummyarm.twin.patient import ActivePatient
from dummyarm.twin.sensors import PotentiometerModel

MOTIONS = ("paper", "active")
nan_ = float("nan")
HEADER = (
    f"{'arm':<12} {'motion':<6} | {'stop':<10} {'time':>6} {'line':>6} {'%':>4} | {'elev':>5} {'turn':>5} "
    f"{'travel':>6} {'F max':>5} {'v lift':>6} {'v low':>5} | {'|e l1|':>6} {'|e l2|':>6} {'|e sh|':>6} "
    f"{'false':>5} | {'wall':>5}"
)


@dataclass(frozen=True)
class Arm:
    name: str
    l1: float
    l2: float
    seed: int = 0
    exp: int | None = None
    slip_mm: float = 0.0
    pot_gain_error: float = 0.0
    pot_offset_counts: float = 0.0
    backlash_deg: float = 0.0
    patient: str | None = None  # ActivePatient's "resist:NM"


def seeded_arms(n: int) -> list[Arm]:
    params = hw.load()
    rng = np.random.default_rng(2021)
    arms = []
    for s in range(1, n + 1):
        l1, l2 = float(rng.uniform(*params.l1_range_mm)), float(rng.uniform(*params.l2_range_mm))
        slip, gain, offset, backlash = (
            float(rng.uniform(-2.5, 2.5)),
            float(rng.uniform(0.0, 0.02)),
            float(rng.uniform(0.0, 5.0)),
            float(rng.uniform(0.0, 1.0)),
        )
        resist = float(rng.uniform(10.0, 20.0))
        patient = f"resist:{resist:.0f}" if s % 5 == 0 else None
        arms.append(
            Arm(f"seed {s} {l1:.0f}/{l2:.0f}", l1, l2, s, None, slip, gain, offset, backlash, patient)
        )
    return arms


def run_arm(arm: Arm, motion: str, speed: float, tmp: Path) -> dict:
    params = hw.load().with_lengths(arm.l1, arm.l2)
    pots = PotentiometerModel.of(
        params, arm.seed, arm.pot_gain_error, arm.pot_offset_counts, arm.backlash_deg
    )
    patient = ActivePatient.parse(arm.patient) if arm.patient else None
    return run_one(arm.l1, arm.l2, motion, speed, arm.seed, patient, tmp, pots, arm.slip_mm)


def run_one(
    l1: float,
    l2: float,
    motion: str,
    speed: float,
    seed: int,
    patient: Any,
    tmp: Path,
    pots: PotentiometerModel | None = None,
    slip_mm: float = 0.0,
) -> dict:
    sys.setswitchinterval(2e-4)  # as the CLI does for the lock-step twin
    params = hw.load()
    icfg = IdentifyConfig(
        rules=StopRules.for_arm(params),
        speed_fraction=speed,
        capture=CaptureConfig(params=params, write_rrd=False),
        view_rrd=False,
        motion=motion,
    )
    cfg = TwinConfig(
        l1,
        l2,
        bench=BenchOptions(seed=seed),
        speed_fraction=speed,
        patient=patient,
        pots=pots,
        slip_mm=slip_mm,
    )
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
        # the robot's measured joints' peak over the speed limit, lifting and from the stop to rest
        "speed_lift": d["peak_joint_speed_share"],
        "speed_after": d["peak_joint_speed_share_after_stop"],
        "e1": e1,
        "e2": e2,
        "esh": esh,
        "false_determined": bool(d["determined"] and wrong),
        "detail": d["stop"]["detail"],
        "lowered": d["lowered"],
        "wall_s": wall,
        "slip_mm": truth.get("grasp_slip_mm", 0.0),
    }


def _row(name: str, motion: str, r: dict) -> str:
    share = 100.0 * r["time_s"] / r["line_s"] if r["time_s"] and r["line_s"] else nan_
    t, line, turn = r["time_s"] or nan_, r["line_s"] or nan_, r["turn_deg"] or nan_
    return (
        f"{name:<12} {motion:<6} | {r['reason'] or '-':<10} {t:>6.1f} {line:>6.1f} {share:>4.0f} | "
        f"{r['elevation_deg']:>5.1f} {turn:>5.1f} {r['travel_deg'] or nan_:>6.0f} "
        f"{r['peak_force_n']:>5.1f} {r['speed_lift']:>6.2f} {r['speed_after']:>5.2f} | "
        f"{r['e1']:>6.2f} {r['e2']:>6.2f} {r['esh']:>6.2f} "
        f"{'YES' if r['false_determined'] else 'no':>5} | {r['wall_s']:>5.0f}"
    )


def _means(rows: list[dict], motion: str) -> str:
    mine = [r for r in rows if r["motion"] == motion]
    if not mine:
        return ""
    m = {k: float(np.nanmean([r[k] for r in mine])) for k in ("e1", "e2", "esh", "peak_force_n")}
    share = [r["time_s"] / r["line_s"] for r in mine if r["time_s"] and r["line_s"]]
    speed = max(max(r["speed_lift"], r["speed_after"]) for r in mine)
    return (
        f"{motion:<6} mean |error| l_h1 {m['e1']:.2f} mm, l_h2 {m['e2']:.2f} mm, shoulder {m['esh']:.2f} mm; "
        f"peak force {max(r['peak_force_n'] for r in mine):.1f} N; "
        f"measured joints at most {speed:.2f} x the limit; "
        f"time to the stop {100 * max(share):.0f} % of the line at most; "
        f"stops {sorted({r['reason'] for r in mine})}; "
        f"false determined {sum(r['false_determined'] for r in mine)}; "
        f"force excursions {sum(r['excursions'] for r in mine)}"
    )


def _job(job: tuple[Arm, str, float, str]) -> dict:
    arm, motion, speed, tmp = job
    try:
        return {**run_arm(arm, motion, speed, Path(tmp)), "motion": motion, "arm": arm}
    except DummyarmError as e:  # refused before anything moved (a grasp posture out of range)
        return {"motion": motion, "arm": arm, "refused": str(e)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, default=len(EXPERIMENTS), help="the first N of the paper's six")
    ap.add_argument("--seeds", type=int, default=20, help="seeded arms")
    ap.add_argument("--speed", type=float, default=0.025, help="share of joint speed (the paper's 0.025)")
    ap.add_argument("--no-patient", action="store_true")
    ap.add_argument("--skip-seeds", type=int, default=0, help="leave out the first N seeded arms")
    ap.add_argument("--motions", default=",".join(MOTIONS), help="paper,active (default both)")
    ap.add_argument(
        "--jobs", type=int, default=1, choices=(1, 2), help="runs at once (each in its own process)"
    )
    args = ap.parse_args()
    motions = [m for m in args.motions.split(",") if m]
    if not motions or any(m not in MOTIONS for m in motions):
        ap.error(f"--motions takes {', '.join(MOTIONS)}")
    paper = {(int(r["exp"]), r["method"]): r for r in paper_rows()}
    arms = [Arm(f"exp {e} {l1:.0f}/{l2:.0f}", l1, l2, 0, e) for e, l1, l2 in EXPERIMENTS[: args.sizes]]
    arms += seeded_arms(args.seeds)[args.skip_seeds :]
    if not args.no_patient:
        arms.append(Arm("resist:15", 300.0, 200.0, 0, None, patient="resist:15"))
    print(f"identify --twin at {args.speed:g} of joint speed (the paper: 0.025); times on the robot clock")
    print(HEADER)
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        jobs = [(arm, motion, args.speed, tmp) for arm in arms for motion in motions]
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(args.jobs, maxtasksperchild=1) as pool:
            done_exp: set[int] = set()
            for r in pool.imap(_job, jobs):
                arm = r["arm"]
                if "refused" in r:
                    print(f"{arm.name:<12} {r['motion']:<6} | refused: {r['refused']}", flush=True)
                    continue
                rows.append(r)
                print(_row(arm.name, r["motion"], r), flush=True)
                if arm.patient or arm.slip_mm:
                    print(
                        f"{'':<12} {r['motion']:<6} | slip {r['slip_mm']:+.1f} mm, "
                        f"{arm.patient or 'passive'}: {r['detail']}",
                        flush=True,
                    )
                if arm.exp is not None and arm.exp not in done_exp and r["motion"] == motions[-1]:
                    done_exp.add(arm.exp)
                    ht, ls = paper[(arm.exp, "HT")], paper[(arm.exp, "LS")]
                    print(
                        f"{'':<12} paper  | Table 1, whole line: HT l_h1 {ht['l_h1_est']} l_h2 "
                        f"{ht['l_h2_est']} (shoulder RMSE {ht['mu_shoulder']:.1f} mm); "
                        f"LS l_h1 {ls['l_h1_est']} l_h2 {ls['l_h2_est']} "
                        f"(shoulder {ls['mu_shoulder']:.1f} mm)",
                        flush=True,
                    )
    passive = [r for r in rows if not r["arm"].patient]
    for motion in motions:
        print(_means(passive, motion))
    for r in rows:
        if r["arm"].patient and r["reason"] != "force":
            print(f"active patient {r['arm'].name} ({r['motion']}) did not stop on force: {r['reason']}")


if __name__ == "__main__":
    main()
