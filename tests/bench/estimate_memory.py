"""Memory and time of `dummyarm estimate` against the number of input rows (issue: <= 200 B/row, linear).

A synthetic identification path is written at a higher and higher sample rate (the same motion,
more rows; the robot rests for the first quarter of them, as before a lift), then two child
processes run on the file, one after the other: `dummyarm estimate FILE --method all --json`
and, as the baseline, a plain numpy read of the same CSV (`np.loadtxt`, the four columns as
float64). Each one's peak RSS (ru_maxrss) and wall time are measured. B/row is the marginal
cost, the difference to the next smaller file per added row, so the interpreter's and libraries'
own memory and the estimators' fixed work on up to 20000 decimated points (about 90 MB) do not
count. Run: `python tests/bench/estimate_memory.py [ROWS ...]` (default 1e5 1e6; 1e7 takes a few
minutes).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from dummyarm.estimate.synthetic import PathSpec, synthetic_path

REST_FRACTION = 0.25
# ru_maxrss of RUSAGE_CHILDREN is the maximum over all children so far: each run is measured in
# its own grandchild, which reports its own peak through this wrapper
WRAPPER = (
    "import resource, subprocess, sys, time; t0 = time.perf_counter(); "
    "rc = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL).returncode; "
    "w = time.perf_counter() - t0; "
    "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024, w, rc)"
)
BASELINE = "import sys, numpy as np; a = np.loadtxt(sys.argv[1], delimiter=',', skiprows=1); print(a.shape)"


def write(path: Path, rows: int) -> None:
    base, _ = synthetic_path(PathSpec(n_points=3000, lift_end_deg=35.0), seed=1)
    t = np.linspace(0.0, 30.0, rows)
    u = np.clip((np.linspace(0.0, 1.0, rows) - REST_FRACTION) / (1.0 - REST_FRACTION), 0.0, 1.0)
    s = u * base.t_s[-1]
    cols = [np.interp(s, base.t_s, c) for c in (base.x_mm, base.z_mm, base.psi_rad)]
    rng = np.random.default_rng(0)
    x, z = cols[0] + rng.normal(0, 0.3, rows), cols[1] + rng.normal(0, 0.3, rows)
    with open(path, "w") as f:
        f.write("t,x,z,psi\n")
        for i in range(0, rows, 1 << 20):
            block = np.column_stack((t, x, z, cols[2]))[i : i + (1 << 20)]
            np.savetxt(f, block, fmt="%.6f", delimiter=",")


def measure(argv: list[str]) -> tuple[float, float]:
    """(peak RSS bytes, wall s) of one command, run alone in its own process."""
    out = subprocess.run([sys.executable, "-c", WRAPPER, *argv], capture_output=True, text=True, check=True)
    rss, wall, rc = out.stdout.split()
    if int(rc):
        raise SystemExit(f"{argv} failed")
    return float(rss), float(wall)


def main() -> None:
    sizes = [int(float(a)) for a in sys.argv[1:]] or [100_000, 1_000_000]
    sizes = sorted(set([10_000, *sizes]))
    runs = {
        "estimate": lambda p: [sys.executable, "-m", "dummyarm.cli", "estimate", str(p), "--json"],
        "loadtxt": lambda p: [sys.executable, "-c", BASELINE, str(p)],
    }
    print(f"load average at start: {os.getloadavg()[0]:.1f} (2 cores, shared)")
    head = ("rows", "run", "peak MB", "B/row", "wall s", "us/row", "RSS/base", "wall/base")
    print("{:>10} {:9} {:>8} {:>6} {:>7} {:>7} {:>8} {:>9}".format(*head))
    prev: dict[str, tuple[int, float]] = {}
    with tempfile.TemporaryDirectory() as d:
        for n in sizes:
            p = Path(d) / f"p{n}.csv"
            write(p, n)
            got = {name: measure(argv(p)) for name, argv in runs.items()}
            for name, (rss, wall) in got.items():
                n0, rss0 = prev.get(name, (n, rss))
                per_row = (rss - rss0) / (n - n0) if n > n0 else float("nan")
                prev[name] = (n, rss)
                b_rss, b_wall = got["loadtxt"]
                print(
                    f"{n:>10} {name:9} {rss / 1e6:>8.0f} {per_row:>6.0f} {wall:>7.1f} "
                    f"{wall / n * 1e6:>7.2f} {rss / b_rss:>8.2f} {wall / b_wall:>9.2f}"
                )
            p.unlink()


if __name__ == "__main__":
    main()
