"""Per-sample cost of the online estimator (issue: <= 1 ms per update at 300 points), beside the batch.

Feeds a 300-sample path (the paper's length) and a twin path (about 1400 samples at 40 % speed)
sample by sample into `OnlineEstimator.update` and times every call; the batch fit on the whole
path, which a naive live view would re-run per sample, is timed in the same process, and
batch/mean is how many updates cost as much as one batch fit. dl1: the final online l_h1 minus
the batch fit's.
Run: `python tests/bench/estimate_online_bench.py [--quick]` (--quick: the 300-sample path alone).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np
from dummyarm.estimate import estimate_fit
from dummyarm.estimate.online import OnlineEstimator
from dummyarm.estimate.synthetic import PathSpec, synthetic_path
from dummyarm.twin.paths import TwinPathSpec, twin_path


def feed(path) -> tuple[np.ndarray, object]:
    online = OnlineEstimator()
    ts = np.empty(len(path))
    state = None
    for i, row in enumerate(zip(path.t_s, path.x_mm, path.z_mm, path.psi_rad, strict=True)):
        t0 = time.perf_counter()
        state = online.update(*row)
        ts[i] = time.perf_counter() - t0
    return ts, state


def main() -> None:
    cases = {
        "synthetic, 300 samples": synthetic_path(PathSpec(lift_end_deg=35.0), seed=1),
    }
    if "--quick" not in sys.argv[1:]:
        cases["twin 300/200, K 130"] = twin_path(TwinPathSpec(300.0, 200.0, 130.0))
    print(f"load average at start: {os.getloadavg()[0]:.1f} (2 cores, shared)")
    head = ("path", "n", "mean ms", "median", "p99", "max", "batch ms", "batch/mean", "dl1 mm")
    print("{:24} {:>5} {:>8} {:>8} {:>8} {:>8} {:>9} {:>10} {:>7}".format(*head))
    for name, (path, _) in cases.items():
        ts, state = feed(path)
        t0 = time.perf_counter()
        batch = estimate_fit(path)
        tb = time.perf_counter() - t0
        print(
            f"{name:24} {len(path):>5} {ts.mean() * 1e3:>8.3f} {np.median(ts) * 1e3:>8.3f} "
            f"{np.percentile(ts, 99) * 1e3:>8.2f} {ts.max() * 1e3:>8.1f} {tb * 1e3:>9.1f} "
            f"{tb / ts.mean():>10.0f} {state.l1_mm - batch.l1_mm:>7.2f}"
        )


if __name__ == "__main__":
    main()
