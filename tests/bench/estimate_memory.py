"""Memory and time of `dummyarm estimate` against the number of input rows (issue: <= 200 B/row, linear).

A synthetic identification path is written at a higher and higher sample rate (the same motion,
more rows), then `dummyarm estimate FILE --method M --json` runs in a child process; its peak RSS
(ru_maxrss) and wall time are measured. The marginal cost per row is the difference to the
smallest file, so the interpreter's and libraries' own ~150 MB do not count. Run:
`python tests/bench/estimate_memory.py [ROWS ...]` (default 1e5 1e6; 1e7 takes a few minutes).
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from dummyarm.estimate.synthetic import PathSpec, synthetic_path


def write(path: Path, rows: int) -> None:
    base, _ = synthetic_path(PathSpec(n_points=3000, lift_end_deg=35.0), seed=1)
    t = np.linspace(0.0, 30.0, rows)
    s = np.linspace(0.0, base.t_s[-1], rows)
    cols = [np.interp(s, base.t_s, c) for c in (base.x_mm, base.z_mm, base.psi_rad)]
    rng = np.random.default_rng(0)
    x, z = cols[0] + rng.normal(0, 0.3, rows), cols[1] + rng.normal(0, 0.3, rows)
    with open(path, "w") as f:
        f.write("t,x,z,psi\n")
        for i in range(0, rows, 1 << 20):
            block = np.column_stack((t, x, z, cols[2]))[i : i + (1 << 20)]
            np.savetxt(f, block, fmt="%.6f", delimiter=",")


def measure(path: Path, method: str) -> tuple[float, float]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "dummyarm.cli", "estimate", str(path), "--method", method, "--json"],
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - t0
    if proc.returncode:
        raise SystemExit(proc.stderr)
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return max(peak, before) * 1024.0, wall  # ru_maxrss is in KiB on Linux (max over children so far)


def main() -> None:
    sizes = [int(float(a)) for a in sys.argv[1:]] or [100_000, 1_000_000]
    sizes = sorted(set([10_000, *sizes]))
    print(
        f"{'rows':>10} {'method':6} {'peak RSS MB':>11} {'B/row (marginal)':>17} {'wall s':>7} {'us/row':>7}"
    )
    with tempfile.TemporaryDirectory() as d:
        for method in ("all",):
            base_rss = None
            for n in sizes:
                p = Path(d) / f"p{n}.csv"
                write(p, n)
                rss, wall = measure(p, method)  # children's max: run sizes in increasing order
                base_rss = rss if base_rss is None else base_rss
                per_row = (rss - base_rss) / (n - sizes[0]) if n > sizes[0] else float("nan")
                print(
                    f"{n:>10} {method:6} {rss / 1e6:>11.0f} {per_row:>17.0f} {wall:>7.1f} "
                    f"{wall / n * 1e6:>7.2f}"
                )
                p.unlink()


if __name__ == "__main__":
    main()
