"""Soak: a long capture at 1 kHz FRI and 100 Hz dummy with random faults, stamps against truth.

The emulated devices run in a child process (the dummy on a pty behind a stable link, an FRI
controller over loopback UDP); this process captures with `dummyarm.capture.record`. At random
times it injects: valid-but-stale FRI datagrams (an earlier session's clock), single-bit-flipped
copies of datagrams just received, and an unplug/replug of the dummy. At the end it prints, per
stream, samples lost (and how many of those the faults explain), quarantined, drained, the stamp
error against the devices' true clocks (p50/p99/max, after the first second), and the process's
RSS over time. Targets (issue 12): 0 unexplained loss, p99 <= 1 ms, flat memory.

Truth: CLOCK_MONOTONIC is system-wide, so the child's clocks are known here: the dummy's
instant is its emulator's start plus the device time (through its drift), the controller's
timestamp is the monotonic clock on the epoch below.

Usage: python tests/bench/soak_bench.py [--minutes M] [--seed S]   (default 10 minutes)
"""

from __future__ import annotations

import argparse
import collections
import random
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

FRI_PERIOD_MS = 1
CONTROLLER_EPOCH_NS = 1_700_000_000 * 10**9
DRIFT_PPM = 250.0


def _devices(port: int, link: str) -> None:
    """Child: the dummy and the controller; 'replug' on stdin pulls and re-plugs the cable."""
    from dummyarm.dummy.emulated_port import EmulatedDummy
    from dummyarm.dummy.emulator import DummyDevice, sine_sweep
    from dummyarm.robot.fri.emulator import EmulatedFriController, JointState

    q0 = np.array([0.1, 0.5, 0.0, -1.4, 0.0, 0.8, 0.0])

    def joints() -> JointState:
        now = time.monotonic_ns()
        q = q0.copy()
        q[1] += 0.1 * np.sin(now * 1e-9)
        return JointState(position_rad=q, timestamp_ns=now + CONTROLLER_EPOCH_NS)

    device = DummyDevice(sine_sweep([500.0] * 6, 80.0, 2.0), noise_counts=0.3, seed=1)
    device.drift_ppm = DRIFT_PPM
    with EmulatedDummy(device, link=link) as emu:
        ctl = EmulatedFriController(joints, client=("127.0.0.1", port), send_period_ms=FRI_PERIOD_MS)
        ctl.open_session()
        ctl.start()
        print(f"{emu._t_start!r}", flush=True)
        for line in sys.stdin:
            if line.strip() == "replug":
                emu.unplug()
                time.sleep(0.3)
                emu.replug()
            elif line.strip() == "stats":
                print(
                    f"lost {emu.samples_lost_unplugged} {device.stats['tx_dropped']} {emu.lost_bytes}",
                    flush=True,
                )
        ctl.close()


def _stale_datagram(seq: int, age_s: float) -> bytes:
    """A valid LBR monitoring message whose clock reads `age_s` ago (an earlier session's)."""
    from dummyarm.robot.fri import fri_pb2
    from dummyarm.robot.fri.messages import LBR_MONITORING_MESSAGE_ID, SessionState

    m = fri_pb2.FRIMonitoringMessage()
    m.header.messageIdentifier = LBR_MONITORING_MESSAGE_ID
    m.header.sequenceCounter = seq
    m.header.reflectedSequenceCounter = 0
    m.connectionInfo.sessionState = SessionState.MONITORING_READY
    m.connectionInfo.quality = fri_pb2.GOOD
    m.connectionInfo.sendPeriod = FRI_PERIOD_MS
    m.connectionInfo.receiveMultiplier = 1
    m.monitorData.measuredJointPosition.value.extend([0.1, 0.5, 0.0, -1.4, 0.0, 0.8, 0.0])
    t = time.monotonic_ns() + CONTROLLER_EPOCH_NS - int(age_s * 1e9)
    m.monitorData.timestamp.sec, m.monitorData.timestamp.nanosec = divmod(t, 1_000_000_000)
    return m.SerializeToString()


class _Faults:
    """Injects faults at random times; keeps the tally the report explains losses with."""

    def __init__(
        self, rng: random.Random, address: tuple[str, int], child: subprocess.Popen, recent: collections.deque
    ):
        self.rng, self.address, self.child, self.recent = rng, address, child, recent
        self.tally: collections.Counter[str] = collections.Counter()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.stop = threading.Event()

    def run(self, mean_gap_s: float) -> None:
        while not self.stop.wait(self.rng.expovariate(1.0 / mean_gap_s)):
            kind = self.rng.choice(["stale", "stale", "flip", "flip", "replug"])
            if kind == "stale":
                for _ in range(self.rng.randint(1, 20)):
                    self.sock.sendto(
                        _stale_datagram(self.rng.randrange(1 << 32), self.rng.uniform(1, 300)), self.address
                    )
                    self.tally["stale_sent"] += 1
            elif kind == "flip" and self.recent:
                for _ in range(self.rng.randint(1, 20)):
                    d = bytearray(self.rng.choice(list(self.recent)))
                    bit = self.rng.randrange(len(d) * 8)
                    d[bit // 8] ^= 1 << (bit % 8)
                    self.sock.sendto(bytes(d), self.address)
                    self.tally["flips_sent"] += 1
            elif kind == "replug" and self.tally["replugs"] < 3:
                self.child.stdin.write("replug\n")
                self.child.stdin.flush()
                self.tally["replugs"] += 1


def _rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def _errors(out: Path, t_start_s: float) -> dict[str, np.ndarray]:
    from dummyarm.capture.replay import decode_serial
    from dummyarm.dummy.emulator import DummyDevice
    from dummyarm.robot.fri import fri_pb2
    from dummyarm.session.reader import load

    s = load(out)
    after = s.meta["started_host_ns"] + 1_000_000_000
    t_recv, t_us, counts10 = decode_serial(s.raw["serial"], collections.Counter())
    angles = s.calibration.angles_rad(counts10)
    by_key = {(int(r), a.tobytes()): int(t) for r, a, t in zip(t_recv, angles, t_us, strict=True)}
    device = DummyDevice(lambda t: (0,) * 6)
    device.drift_ppm = DRIFT_PPM
    out_err: dict[str, np.ndarray] = {}
    dummy = []
    # Device time restarts count from the reconnect's bridge; only the first run's truth is exact.
    for r, a, stamp in zip(s.dummy.t_host_ns, s.dummy.angles_rad, s.dummy.t_ns, strict=True):
        t = by_key.get((int(r), a.tobytes()))
        if t is not None and r >= after:
            dummy.append(stamp - (t_start_s + device.true_s(t)) * 1e9)
    out_err["dummy"] = np.array(dummy) * 1e-6
    stamps = dict(zip(s.robot.t_host_ns.tolist(), s.robot.t_ns.tolist(), strict=True))
    robot, seqs = [], []
    for r, data in s.raw["fri"]:
        if r in stamps:
            msg = fri_pb2.FRIMonitoringMessage.FromString(data)
            seqs.append(msg.header.sequenceCounter)
            if r >= after:
                ts = msg.monitorData.timestamp
                robot.append(stamps[r] - (ts.sec * 1_000_000_000 + ts.nanosec - CONTROLLER_EPOCH_NS))
    out_err["robot"] = np.array(robot) * 1e-6
    # The controller counts every datagram it sends: the stamped ones' counters, in receive
    # order, show what of its stream the session is missing (injected datagrams are not in it).
    out_err["robot_seq"] = np.array(seqs, np.int64)
    return out_err


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fault-every-s", type=float, default=10.0, help="mean time between faults")
    args = parser.parse_args(argv)
    from dummyarm.capture.record import CaptureConfig, record
    from dummyarm.dummy.links.serial import SerialDummyLink
    from dummyarm.robot.fri.client import FriStream

    recent: collections.deque[bytes] = collections.deque(maxlen=200)

    class TappedFri(FriStream):  # keeps the last datagrams, the bit flips' originals
        def _tap(self, record):
            recent.append(record.data)
            super()._tap(record)

    tmp = Path(tempfile.mkdtemp(prefix="dummyarm-soak-"))
    link = tmp / "dummy-tty"
    rss: list[tuple[float, float]] = []
    with TappedFri(port=0, host="127.0.0.1") as fri:
        child = subprocess.Popen(
            [sys.executable, __file__, "--child", str(fri.address[1]), str(link)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        t_start_s = float(child.stdout.readline())
        faults = _Faults(random.Random(args.seed), fri.address, child, recent)
        injector = threading.Thread(target=faults.run, args=(args.fault_every_s,), daemon=True)
        t0 = time.monotonic()

        def status(_s) -> None:
            if not rss or time.monotonic() - t0 - rss[-1][0] >= 10.0:
                rss.append((time.monotonic() - t0, _rss_mb()))

        with SerialDummyLink(str(link)) as dummy:
            injector.start()
            result = record(
                dummy,
                fri,
                tmp / "session",
                CaptureConfig(write_rrd=False, on_status=status),
                duration_s=args.minutes * 60,
            )
            faults.stop.set()
            injector.join()
            child.stdin.write("stats\n")
            child.stdin.flush()
            lost_unplugged, tx_dropped, bridge_lost_bytes = map(int, child.stdout.readline().split()[1:])
        child.stdin.close()
        child.wait(timeout=10)
    meta = result.meta
    err = _errors(tmp / "session", t_start_s)
    print(f"soak: {args.minutes:g} min, faults {dict(faults.tally)}, ended_cleanly {result.ended_cleanly}")
    d_stats, r_stats = meta["dummy"]["stats"], meta["robot"]["stats"]
    print(
        f"dummy: lost {d_stats.get('lost_samples', 0)} (unplugged {lost_unplugged}, unexplained "
        f"{d_stats.get('lost_samples', 0) - lost_unplugged}), resets {d_stats.get('device_resets', 0)}; "
        f"device tx_dropped {tx_dropped}, bridge lost bytes {bridge_lost_bytes}"
    )
    print(f"dummy link stats: {dict(d_stats)}")
    seq = err["robot_seq"]
    steps = np.diff(seq)
    missing = int(np.sum(steps[steps > 0] - 1)) if seq.size else 0
    print(
        f"robot: missing from the recorded stream {missing} (counter gaps among the stamped "
        f"datagrams; {int(np.sum(steps <= 0))} out of order), queue overflow "
        f"{r_stats.get('queue_overflow', 0)}, rejected "
        f"{sum(v for k, v in r_stats.items() if k.startswith('rejected_'))}; the wire's own counters, "
        f"which the injected datagrams also move: seq_lost {r_stats.get('seq_lost', 0)}, "
        f"out of order {r_stats.get('seq_out_of_order', 0)}, implausible {r_stats.get('seq_implausible', 0)}"
    )
    print(
        f"{'stream':>6} {'recorded':>9} {'quarantined':>11} {'drained':>8} {'segments':>8} "
        f"{'p50 ms':>8} {'p99 ms':>8} {'max ms':>8}"
    )
    for kind in ("dummy", "robot"):
        tl = meta[kind]["timeline"]
        e = np.abs(err[kind])
        q = np.quantile(e, [0.5, 0.99]) if e.size else [np.nan, np.nan]
        print(
            f"{kind:>6} {meta['counts'].get(kind + '_samples', 0):>9} {tl['quarantined']:>11} "
            f"{tl['backlog_drained']:>8} {tl['segments']:>8} {q[0]:>8.3f} {q[1]:>8.3f} "
            f"{(e.max() if e.size else np.nan):>8.3f}"
        )
    print("RSS over time: " + "  ".join(f"{t:.0f}s {mb:.0f}MB" for t, mb in rss))


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        _devices(int(sys.argv[2]), sys.argv[3])
    else:
        main()
