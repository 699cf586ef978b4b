"""Firmware timing in the simavr harness, beside the original firmware's millis() loop.

Runs the real ELFs (build/firmware, `make firmware sim` first) and prints one table: sampling
period and its jitter, interrupt time per sample, interrupt load, bytes per second, and the
highest rate each exact baud carries without losing a sample. The baseline is
firmware/legacy (the original TaISLab loop: millis() busy-wait, blocking analogRead, CSV at
250000 baud), run in the same harness in the same process.
"""

from __future__ import annotations

import itertools
import json
import statistics
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from dummyarm.dummy.protocol import Accepted, Deframer, Sample, SampleFlag, SetRate, encode
from dummyarm.dummy.simavr import firmware_elf, harness_path, launch_harness

FW = firmware_elf().parent
SIM = harness_path()
F_CPU_HZ = 16_000_000
# ATmega2560 vector numbers (datasheet table 14-1).
TIMER1_COMPA, ADC_VECT = 17, 29
RUN_S = 10.0
SWEEP_S = 2.0
SWEEP_RATES = (500, 700, 800, 850, 900, 950, 1000)
BAUDS = (250_000, 500_000, 1_000_000)
if "--quick" in sys.argv[1:]:  # the suite's smallest size: every row, from short runs
    RUN_S, SWEEP_S, SWEEP_RATES, BAUDS = 1.0, 0.5, (500, 1000), (500_000,)


@dataclass
class Run:
    wire: bytes
    eol_us: list[int]
    isr: dict
    sim_s: float


def simulate(elf: Path, seconds: float, commands: bytes = b"", eol_byte: int = 0) -> Run:
    with tempfile.TemporaryDirectory() as tmp:
        eol, isr = Path(tmp) / "eol.txt", Path(tmp) / "isr.json"
        args = ["--duration", str(seconds), "--tx-times", str(eol), "--eol-byte", str(eol_byte)]
        pipes = {"stdin": subprocess.PIPE, "stdout": subprocess.PIPE, "stderr": subprocess.PIPE}
        proc = launch_harness(*args, "--isr-stats", str(isr), elf=elf, **pipes)
        out, err = proc.communicate(commands)
        if proc.returncode != 0:
            raise subprocess.CalledProcessError(proc.returncode, proc.args, out, err)
        stats = json.loads(isr.read_text())
        return Run(out, [int(x) for x in eol.read_text().split()], stats, stats["cycles"] / F_CPU_HZ)


def samples_of(run: Run) -> list[tuple[int, Sample]]:
    return [
        (a.decoded.seq, a.decoded.frame)
        for a in Deframer().feed(run.wire)
        if isinstance(a, Accepted) and isinstance(a.decoded.frame, Sample)
    ]


def lossless(run: Run, settle_us: int = 100_000) -> bool:
    got = [(seq, s) for seq, s in samples_of(run) if s.t_us > settle_us]
    gaps = any((b[0] - a[0]) & 0xFFFF != 1 for a, b in itertools.pairwise(got))
    dropped = any(s.flags & SampleFlag.TX_DROPPED for _, s in got)
    return bool(got) and not gaps and not dropped


def jitter(times_us: list[int]) -> tuple[float, float, float]:
    """Mean period, standard deviation and worst deviation from the mean, in us."""
    d = [b - a for a, b in itertools.pairwise(times_us)]
    mean = statistics.fmean(d)
    return mean, statistics.pstdev(d), max(abs(x - mean) for x in d)


def isr_us_per_sample(run: Run, n_samples: int) -> float:
    v = run.isr["vectors"]
    cycles = sum(v.get(str(k), {}).get("cycles", 0) for k in (TIMER1_COMPA, ADC_VECT))
    return cycles / F_CPU_HZ * 1e6 / max(n_samples, 1)


def isr_load(run: Run) -> float:
    return sum(x["cycles"] for x in run.isr["vectors"].values()) / run.isr["cycles"]


def max_lossless_rate(elf: Path) -> str:
    best = 0
    for rate in SWEEP_RATES:
        if not lossless(simulate(elf, SWEEP_S, encode(SetRate(rate), 1))):
            break
        best = rate
    return f">= {best} (firmware max)" if best == SWEEP_RATES[-1] else str(best)


def main() -> None:
    needed = [FW / "dummyarm.elf", FW / "legacy.elf", SIM]
    if not all(p.exists() for p in needed):
        sys.exit("firmware_bench: run `make firmware sim` first")
    with ThreadPoolExecutor(max_workers=2) as pool:
        legacy_f = pool.submit(simulate, FW / "legacy.elf", RUN_S, b"", ord("\n"))
        new100_f = pool.submit(simulate, FW / "dummyarm.elf", RUN_S)
        new1k_f = pool.submit(simulate, FW / "dummyarm.elf", RUN_S, encode(SetRate(1000), 1))
        sweep_f = {
            baud: pool.submit(
                max_lossless_rate, FW / ("dummyarm.elf" if baud == 500_000 else f"dummyarm-{baud}.elf")
            )
            for baud in BAUDS
        }
        legacy, new100, new1k = legacy_f.result(), new100_f.result(), new1k_f.result()
        sweep = {b: f.result() for b, f in sweep_f.items()}

    rows: list[tuple[str, str, str, str]] = []
    s100 = [s for _, s in samples_of(new100)][1:]
    s1k = [s for _, s in samples_of(new1k) if s.t_us > 100_000]
    lines = legacy.eol_us[2:]  # the first lines carry boot time
    frames100 = new100.eol_us[2:]
    frames1k = new1k.eol_us[-len(s1k) :]

    def fmt(m: tuple[float, float, float]) -> str:
        return f"{m[0]:.1f} / {m[1]:.2f} / {m[2]:.1f}"

    rows.append(
        (
            "period from device timestamps, us (mean / sd / worst)",
            "none sent",
            fmt(jitter([s.t_us for s in s100])),
            fmt(jitter([s.t_us for s in s1k])),
        )
    )
    rows.append(
        (
            "period at the serial line, us (mean / sd / worst)",
            fmt(jitter(lines)),
            fmt(jitter(frames100)),
            fmt(jitter(frames1k)),
        )
    )
    rows.append(
        (
            "sampling interrupt time per sample, us",
            "polled in loop",
            f"{isr_us_per_sample(new100, len(s100)):.1f}",
            f"{isr_us_per_sample(new1k, len(s1k)):.1f}",
        )
    )
    rows.append(
        (
            "interrupt load (all vectors), %",
            f"{100 * isr_load(legacy):.2f} (+100 busy-wait)",
            f"{100 * isr_load(new100):.2f}",
            f"{100 * isr_load(new1k):.2f}",
        )
    )
    rows.append(
        (
            "bytes per second on the line",
            f"{len(legacy.wire) / legacy.sim_s:.0f}",
            f"{len(new100.wire) / new100.sim_s:.0f}",
            f"{len(new1k.wire) / new1k.sim_s:.0f}",
        )
    )
    rows.append(
        (
            "harness speed, x real time",
            f"{legacy.sim_s / legacy.isr['wall_s']:.1f}",
            f"{new100.sim_s / new100.isr['wall_s']:.1f}",
            f"{new1k.sim_s / new1k.isr['wall_s']:.1f}",
        )
    )
    legacy_sd, new_sd = jitter(lines)[1], jitter(frames100)[1]

    head = ("metric", "original (millis, CSV 250k)", "dummyarm 100 Hz", "dummyarm 1 kHz")
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(4)]
    print(f"Firmware in simavr, {RUN_S:.0f} s simulated per run")
    for r in [head, tuple("-" * w for w in widths), *rows]:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)))
    ratio = f"{legacy_sd / new_sd:.0f}x" if new_sd else "unbounded (dummyarm's sd is 0)"
    print(f"\nline period jitter (sd), original / dummyarm at 100 Hz: {ratio}")
    print(f"\nhighest rate without loss, x1, {SWEEP_S:.0f} s runs over {SWEEP_RATES} Hz:")
    for baud in BAUDS:
        need = 26 * 10 * 1000 / baud * 100
        print(f"  {baud:>7} baud: {sweep[baud] + ' Hz':>24}   (1 kHz needs {need:.0f} % of the line)")


if __name__ == "__main__":
    main()
