"""Accuracy after decimation: arc length (estimate/decimate.py) against time blocks, on twin lifts.

Each twin lift is recorded 40x as often (`perturb.record_slowly`), resting 60 s before the lift
and 30 s in it (about 0.4 M rows), with 0.3 mm and 0.002 rad of white noise per row. Printed per
path and method: l_h1's error at the twin's own rate with the same noise (no decimation), after
the estimators' decimation by arc length, and after the former decimation by time blocks (means
of consecutive samples, the baseline, run here side by side); `det` is the l_h1 flag. Also the
point counts and how many points the first rest got. Run:
`python tests/bench/estimate_decimation_bench.py [--paths N]` (about a minute for all three).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from dummyarm.arm.path import GraspPath, gap_mask
from dummyarm.estimate import estimate
from dummyarm.estimate.path import MAX_ESTIMATION_SAMPLES, reduce_path
from dummyarm.twin.paths import TwinPathSpec, twin_path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository root, for tests/support
from tests.support.perturb import add_noise, record_slowly

REST_S = 60.0
SPECS = (
    TwinPathSpec(300.0, 200.0, 130.0),
    TwinPathSpec(330.0, 180.0, 160.0),
    TwinPathSpec(270.0, 190.0, 100.0),
)


def time_blocks(path: GraspPath, max_samples: int = MAX_ESTIMATION_SAMPLES) -> GraspPath:
    """The former decimation: means of consecutive samples, never across a gap."""
    n = len(path)
    m = -(-n // max_samples)
    starts = np.union1d(np.arange(0, n, m), np.flatnonzero(gap_mask(path.t_s)) + 1)
    counts = np.diff(np.append(starts, n)).astype(float)

    def mean(a: np.ndarray) -> np.ndarray:
        return np.add.reduceat(a, starts) / counts

    return GraspPath(mean(path.t_s), mean(path.x_mm), mean(path.z_mm), mean(np.unwrap(path.psi_rad)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paths", type=int, default=len(SPECS), help="lifts to run (default: all)")
    args = parser.parse_args()
    head = ("path", "rows", "arc pts", "in rest", "time pts", "method", "native", "arc", "time")
    print("{:16} {:>7} {:>7} {:>7} {:>8} {:6} {:>13} {:>13} {:>13}".format(*head))
    for spec in SPECS[: args.paths]:
        path, truth = twin_path(spec)
        native, _ = add_noise(path, truth, np.random.default_rng(0), 0.3, 0.002)
        slow, slow_truth = record_slowly(path, truth, 40, ((0.0, REST_S), (0.6, 30.0)))
        slow, _ = add_noise(slow, slow_truth, np.random.default_rng(1), 0.3, 0.002)
        arc, blocks = reduce_path(slow), time_blocks(slow)
        in_rest = int(np.sum(arc.t_s < slow.t_s[0] + REST_S - 1.0))
        name = f"{spec.l1_mm:.0f}/{spec.l2_mm:.0f}/K{spec.stiffness_n_m:.0f}"
        for method in ("fit", "ht"):
            cells = []
            for p in (native, slow, blocks):
                r = estimate(p, method)
                cells.append(f"{r.l1_mm - truth.l1_mm:+7.2f} det {int(r.l1_determined)}")
            print(
                f"{name:16} {len(slow):>7} {len(arc):>7} {in_rest:>7} {len(blocks):>8} {method:6} "
                + " ".join(f"{c:>13}" for c in cells)
            )


if __name__ == "__main__":
    main()
