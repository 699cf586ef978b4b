"""Run Table 1's six experiments in the twin and estimate each with HT, LS and the joint fit.

Each experiment is a `dummyarm twin run` (FRI robot, emulated dummy, lock-step on the real wire
paths) in a worker process of its own (the host clock is per process), then the three
estimators read the recorded session exactly as they read a bench's.
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dummyarm.twin.bench import BenchOptions

if TYPE_CHECKING:
    from dummyarm.session.reader import Session

# Table 1: (experiment, l_h1 mm, l_h2 mm), in the paper's order.
EXPERIMENTS: tuple[tuple[int, float, float], ...] = (
    (1, 330.0, 200.0),
    (2, 330.0, 180.0),
    (3, 300.0, 200.0),
    (4, 300.0, 180.0),
    (5, 270.0, 200.0),
    (6, 270.0, 180.0),
)
METHODS = ("ht", "ls", "fit")
# The quasi-static motion has the same path at any speed fraction (docs/twin.md); 0.4 keeps the
# six runs inside the 3-minute budget and gives paths of about the paper's length in samples.
REPRODUCE_SPEED_FRACTION = 0.4


@dataclass
class ExperimentResult:
    exp: int
    session_dir: Path
    rows: list[dict[str, Any]]
    wall_s: float
    sim_s: float
    paths: dict[str, Any]  # arrays for the figures (grasp path, truth, estimates), JSON-ready lists


def run_experiment(
    exp: int, l1_mm: float, l2_mm: float, out_dir: str, speed_fraction: float, seed: int
) -> ExperimentResult:
    """One experiment: the twin run over FRI + emulated dummy, then HT, LS and the joint fit."""
    from dummyarm.estimate.api import estimate
    from dummyarm.estimate.metrics import table1_row
    from dummyarm.session.reader import grasp_path_of, load, truth_of
    from dummyarm.twin.run import RunConfig, run

    t0 = time.perf_counter()
    session = Path(out_dir) / f"exp{exp}"
    cfg = RunConfig(
        l1_mm, l2_mm, bench=BenchOptions(seed=seed + exp), speed_fraction=speed_fraction, write_rrd=False
    )
    result = run(cfg, session, force=True)
    loaded = load(session)  # once: the path, the truth and the figures' off-plane distance
    path = grasp_path_of(loaded)
    truth = truth_of(loaded)
    rows, estimates = [], {}
    for method in METHODS:
        est = estimate(path, method)
        rows.append(table1_row(exp, est, truth))
        estimates[method] = {
            "l1_mm": est.l1_mm,
            "l2_mm": est.l2_mm,
            "shoulder_xz_mm": [est.shoulder_x_mm, est.shoulder_z_mm],
            "elbow_xz_mm": est.elbow_xz_mm.tolist(),
            "q1_rad": est.q1_rad.tolist(),
            "q2_rad": est.q2_rad.tolist(),
            "warnings": list(est.warnings),
        }
    paths = {
        "t_s": path.t_s.tolist(),
        "x_mm": path.x_mm.tolist(),
        "z_mm": path.z_mm.tolist(),
        "psi_rad": path.psi_rad.tolist(),
        "truth_elbow_xz_mm": truth.elbow_xz_mm.tolist(),
        "truth_q1_rad": truth.q1_rad.tolist(),
        "truth_q2_rad": truth.q2_rad.tolist(),
        "shoulder_xz_mm": [truth.shoulder_x_mm, truth.shoulder_z_mm],
        **_off_plane_mm(loaded),
        "estimates": estimates,
    }
    return ExperimentResult(
        exp, session, rows, time.perf_counter() - t0, float(result.trajectories.t_s[-1]), paths
    )


def _off_plane_mm(s: Session) -> dict[str, list[float]]:
    """The grasp's distance from S over time (mm), for Fig. 4's 'deviates a little from S'."""
    from dummyarm.arm.frame import points_in_plane

    return {
        "y_t_s": ((s.robot.t_ns - s.grasp_time_ns) * 1e-9).tolist(),
        "y_mm": points_in_plane(s.frame, s.robot.position_m)[:, 1].tolist(),
    }


def run_all(
    out_dir: Path,
    workers: int = 2,
    speed_fraction: float = REPRODUCE_SPEED_FRACTION,
    seed: int = 0,
    show_progress: bool = True,
) -> list[ExperimentResult]:
    """All six experiments, `workers` at a time, with a progress bar on stderr."""
    results: list[ExperimentResult] = []
    started = time.monotonic()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        pending: set[Future] = {
            pool.submit(run_experiment, exp, l1_mm, l2_mm, str(out_dir), speed_fraction, seed)
            for exp, l1_mm, l2_mm in EXPERIMENTS
        }
        while pending:
            done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            results += [f.result() for f in done]
            if show_progress:
                _bar(len(results), len(EXPERIMENTS), time.monotonic() - started)
    if show_progress:
        print(file=sys.stderr)
    return sorted(results, key=lambda r: r.exp)


def _bar(done: int, total: int, elapsed_s: float, width: int = 30) -> None:
    fill = round(width * done / total)
    print(
        f"\rreproduce [{'#' * fill}{'.' * (width - fill)}] {done}/{total} experiments  {elapsed_s:5.0f} s",
        end="",
        file=sys.stderr,
        flush=True,
    )
