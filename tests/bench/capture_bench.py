"""Capture CPU: process CPU time per second of capture at 1 kHz FRI plus 100 Hz dummy.

The emulated devices (the dummy on a pty, the FRI controller over loopback UDP) run in a child
process, so this process's CPU time is the host side only. Side by side in this process:

- baseline: the same opened links (the serial link's reader, the FRI client's receive-and-reply
  thread) with one thread per stream that receives every record and discards it;
- capture: `dummyarm.capture.record` writing session.mcap and meta.json, without and with the
  rerun recording.

Runs alternate (baseline, capture, capture+rrd, repeated) so drifting machine load hits all
alike. Usage: python tests/bench/capture_bench.py [--seconds S] [--repeats N]
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

FRI_PERIOD_MS = 1


def _devices(port: int) -> None:
    """Child process: the emulated dummy at 100 Hz and an FRI controller at 1 kHz."""
    import numpy as np
    from dummyarm.dummy.emulated_port import EmulatedDummy
    from dummyarm.dummy.emulator import DummyDevice, sine_sweep
    from dummyarm.robot.fri.emulator import EmulatedFriController, JointState

    q0 = np.array([0.1, 0.5, 0.0, -1.4, 0.0, 0.8, 0.0])
    t0 = time.monotonic()

    def joints() -> JointState:
        q = q0.copy()
        q[1] += 0.1 * np.sin(time.monotonic() - t0)
        return JointState(position_rad=q)

    with EmulatedDummy(DummyDevice(sine_sweep([500.0] * 6, 80.0, 2.0))) as emu:
        ctl = EmulatedFriController(joints, client=("127.0.0.1", port), send_period_ms=FRI_PERIOD_MS)
        ctl.open_session()
        ctl.start()
        print(emu.port, flush=True)
        sys.stdin.read()  # until the parent closes our stdin
        ctl.close()


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _discard_backlog(*streams: object) -> None:
    """Records queued between runs would inflate the next run's rates.

    Only those received before the call: on a busy machine decoding a 1 kHz stream's records
    can take longer than they take to arrive, and draining until the queue is empty then never
    ends (the suite at its smallest size sat here for minutes).
    """
    from dummyarm import clock

    now_ns = clock.now_ns()
    for stream in streams:
        while (record := stream.recv(timeout=0)) is not None and record.t_host_ns < now_ns:
            pass


def _baseline(dummy: object, robot: object, seconds: float) -> dict[str, float]:
    _discard_backlog(dummy, robot)
    stop = threading.Event()
    counts = {"dummy": 0, "robot": 0}

    def drain(stream: object, kind: str) -> None:
        while not stop.is_set():
            if stream.recv(timeout=0.1) is not None:
                counts[kind] += 1

    threads = [
        threading.Thread(target=drain, args=a, daemon=True) for a in ((dummy, "dummy"), (robot, "robot"))
    ]
    cpu0, wall0 = time.process_time(), time.monotonic()
    for t in threads:
        t.start()
    time.sleep(seconds)
    stop.set()
    for t in threads:
        t.join()
    cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
    return {
        "cpu_per_s": cpu / wall,
        "dummy_hz": counts["dummy"] / wall,
        "robot_hz": counts["robot"] / wall,
        "mb_per_s": 0.0,
    }


def _capture(dummy: object, robot: object, seconds: float, rrd: bool) -> dict[str, float]:
    from dummyarm.capture.record import CaptureConfig, record

    _discard_backlog(dummy, robot)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "session"
        cpu0, wall0 = time.process_time(), time.monotonic()
        result = record(dummy, robot, out, CaptureConfig(write_rrd=rrd), duration_s=seconds)
        cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
        size = sum(p.stat().st_size for p in out.iterdir())
    c = result.meta["counts"]
    return {
        "cpu_per_s": cpu / wall,
        # Samples are taken for `seconds`; the call's wall time also holds start-up and the end drain.
        "dummy_hz": c.get("dummy_samples", 0) / seconds,
        "robot_hz": c.get("robot_samples", 0) / seconds,
        "mb_per_s": size / wall / 1e6,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--devices", type=int, help=argparse.SUPPRESS)  # child mode: FRI client port
    args = parser.parse_args(argv if argv is not None else sys.argv[1:])
    if args.devices:
        _devices(args.devices)
        return
    from dummyarm.dummy.links.serial import SerialDummyLink
    from dummyarm.robot.fri.client import FriStream

    port = _free_udp_port()
    child = subprocess.Popen(
        [sys.executable, __file__, "--devices", str(port)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        pty = child.stdout.readline().strip()
        with SerialDummyLink(pty) as dummy, FriStream(port=port, host="127.0.0.1") as robot:
            time.sleep(1.0)  # let the FRI session reach MONITORING_READY
            runs: dict[str, list[dict[str, float]]] = {"baseline": [], "capture": [], "capture+rrd": []}
            for _ in range(args.repeats):
                runs["baseline"].append(_baseline(dummy, robot, args.seconds))
                runs["capture"].append(_capture(dummy, robot, args.seconds, rrd=False))
                runs["capture+rrd"].append(_capture(dummy, robot, args.seconds, rrd=True))
    finally:
        child.stdin.close()
        child.wait(timeout=10)
    base = min(r["cpu_per_s"] for r in runs["baseline"])
    print(f"capture CPU, 1 kHz FRI + 100 Hz dummy, {args.repeats} x {args.seconds:g} s per mode (best run)")
    header = ("mode", "CPU s/s", "x baseline", "+CPU s/s", "dummy Hz", "robot Hz", "MB/s")
    widths = (13, 8, 11, 9, 9, 9, 6)
    print(
        " ".join(
            f"{h:<{w}}" if i == 0 else f"{h:>{w}}"
            for i, (h, w) in enumerate(zip(header, widths, strict=True))
        )
    )
    for name, rs in runs.items():
        best = min(rs, key=lambda r: r["cpu_per_s"])
        cpu = best["cpu_per_s"]
        print(
            f"{name:<13} {cpu:8.3f} {cpu / base:11.2f} {cpu - base:9.3f} "
            f"{best['dummy_hz']:9.1f} {best['robot_hz']:9.1f} {best['mb_per_s']:6.2f}"
        )


if __name__ == "__main__":
    main()
