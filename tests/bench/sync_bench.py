"""Sync error of dummyarm.timeline.sync.ClockSync against the naive baseline, under jitter and drift.

A device clock drifting by ±1000 ppm streams at 100 Hz for 120 s; each frame reaches the host
after a latency floor of 1 ms plus jitter (exponential, mean J/3, capped at J) for J from 1 to
16 ms; the device answers a PING every second over the same jittery link. The naive baseline
takes each frame's host receive time as its sampling time. Errors are measured against the known
true host time of each sampling instant over the second half, 60 s (after the first fit settled).
`--quick`: one scenario of 20 s (the suite's smallest size).
"""

from __future__ import annotations

import sys

import numpy as np
from dummyarm.timeline.sync import ClockSync

QUICK = "--quick" in sys.argv[1:]
RATE_HZ = 100
SECONDS = 20 if QUICK else 120
FLOOR_S = 0.001


def scenario(drift_ppm: float, jitter_s: float, pings: bool, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """Errors (s) of ClockSync and of the naive receive time, for one scenario."""
    rng = np.random.default_rng(seed)
    rate = 1.0 + drift_ppm * 1e-6
    t_dev = np.arange(1, SECONDS * RATE_HZ) / RATE_HZ
    true_host = 50.0 + t_dev / rate
    received = true_host + FLOOR_S + rng.exponential(jitter_s / 3, t_dev.size).clip(0, jitter_s)
    sync = ClockSync()
    for k in range(t_dev.size):
        sync.observe(t_dev[k], received[k])
        if pings and k % RATE_HZ == 50:
            send = true_host[k] + 0.002
            up, down = FLOOR_S + rng.exponential(jitter_s / 3, 2).clip(0, jitter_s)
            sync.observe_round_trip(send, (send + up - 50.0) * rate, send + up + down)
    tail = t_dev > SECONDS / 2  # the second half: after the first fit has settled
    ours = np.array([sync.to_host(d) for d in t_dev[tail]]) - true_host[tail]
    return ours, received[tail] - true_host[tail]


def row(label: str, err: np.ndarray) -> str:
    a = np.abs(err) * 1e3
    stats = (np.mean(err) * 1e3, np.median(a), np.percentile(a, 99), a.max())
    return f"{label:<16}" + "".join(f"{v:>9.3f}" for v in stats)


def main() -> None:
    print(__doc__.strip().splitlines()[0])
    print("errors in ms: mean (bias), median |e|, p99 |e|, max |e|; ratio = naive p99 / ours p99\n")
    header = f"{'drift ppm':>9} {'jitter ms':>9}  {'method':<16}" + "".join(
        f"{c:>9}" for c in ("mean", "median", "p99", "max")
    )
    header += "  ratio"
    print(header)
    print("-" * len(header))
    for drift in (1000,) if QUICK else (-1000, 0, 1000):
        for jitter_ms in (4,) if QUICK else (1, 4, 16):
            ours, naive = scenario(drift, jitter_ms * 1e-3, pings=True)
            one_way, _ = scenario(drift, jitter_ms * 1e-3, pings=False)
            ratio = np.percentile(np.abs(naive), 99) / np.percentile(np.abs(ours), 99)
            print(f"{drift:>9} {jitter_ms:>9}  {row('ClockSync+ping', ours)}  {ratio:5.1f}x")
            print(f"{'':>20}{row('ClockSync 1-way', one_way)}")
            print(f"{'':>20}{row('naive receive', naive)}")


if __name__ == "__main__":
    main()
