"""FRI reply latency: the emulated controller against dummyarm's FRI client over loopback UDP.

The controller runs in a child process (as the robot is a separate machine), sending every
1 ms and 5 ms; it measures, per monitoring message, the time until the reply arrives. The
responder is either the FRI client (its reply process, plus a consumer thread here turning every
message into a TCP pose, as capture does) or, as the baseline, a bare UDP echo thread in this
process that returns each datagram untouched. Each runs idle and "loaded": with another thread
of this process busy in pure Python, as capture is while it writes MCAP and logs to rerun; a
thread-based reply then waits for the GIL (up to the 5 ms switch interval). Ratios are against
the idle echo at the same period.

    python tests/bench/fri_bench.py [--seconds S]
"""

from __future__ import annotations

import argparse
import json
import logging
import select
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable

import numpy as np
from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.client import FriStream
from dummyarm.robot.fri.decoder import FriPoseDecoder
from dummyarm.robot.fri.emulator import EmulatedFriController, JointState
from dummyarm.robot.fri.messages import LBR_MONITORING_MESSAGE_ID, decode
from dummyarm.robot.fri.responder import Replier, real_time_priority

_MONITORING = (fri_pb2.FRIMonitoringMessage, LBR_MONITORING_MESSAGE_ID)
Q0 = np.array([0.2, 0.6, -0.1, -1.3, 0.3, 0.9, -0.2])


def _joint_source() -> JointState:
    q = Q0.copy()
    q[0] += 0.1 * np.sin(time.monotonic())
    return JointState(position_rad=q, torque_nm=np.zeros(7))


def _fri_controller(client: tuple[str, int], period_ms: int, seconds: float) -> dict:
    with EmulatedFriController(_joint_source, client=client, send_period_ms=period_ms) as ctl:
        ctl.open_session()
        ctl.start()
        time.sleep(seconds)
        ctl.stop()
        return {
            "latency_ns": list(ctl.reply_latency_ns),
            "sent": ctl.stats["sent"],
            "missed": ctl.stats["missed_replies"],
            "late": ctl.stats["late_replies"],
            "quality": fri_pb2.FRIConnectionQuality.Name(ctl.quality),
        }


def _echo_controller(client: tuple[str, int], period_ms: int, seconds: float) -> dict:
    """Same cadence and datagram size as the controller, sequence number in the first 4 bytes."""
    sample = bytearray(_sample_monitoring())
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    period_s = period_ms / 1000
    sent_at: dict[int, int] = {}
    latency, late, seq = [], 0, 0
    next_s = start_s = time.monotonic()
    while time.monotonic() - start_s < seconds:
        sample[:4] = seq.to_bytes(4, "little")
        sent_at[seq] = time.monotonic_ns()
        sock.sendto(bytes(sample), client)
        seq += 1
        next_s += period_s
        while (remaining := next_s - time.monotonic()) > 0:
            if select.select([sock], [], [], remaining)[0]:
                data = sock.recv(2048)
                n = int.from_bytes(data[:4], "little")
                latency.append(time.monotonic_ns() - sent_at.pop(n))
                late += n != seq - 1
    return {
        "latency_ns": latency,
        "sent": seq,
        "missed": seq - len(latency) + late,  # as the controller counts: late is missed
        "late": late,
        "quality": "-",
    }


def _sample_monitoring() -> bytes:
    captured: list[bytes] = []
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    with EmulatedFriController(_joint_source, client=sink.getsockname()) as ctl:
        ctl.open_session()
        ctl.step()
        captured.append(sink.recv(2048))
    sink.close()
    return captured[0]


def _echo_responder(stop: threading.Event) -> tuple[socket.socket, threading.Thread]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.05)

    def loop() -> None:
        real_time_priority()  # this thread only: the same footing as the FRI reply process
        while not stop.is_set():
            try:
                data, addr = sock.recvfrom(2048)
            except TimeoutError:
                continue
            sock.sendto(data, addr)

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    return sock, thread


def _busy(stop: threading.Event) -> None:
    while not stop.is_set():
        sum(i * i for i in range(20_000))


def run_case(responder: str, period_ms: int, seconds: float, loaded: bool) -> dict:
    stop = threading.Event()
    if loaded:
        threading.Thread(target=_busy, args=(stop,), daemon=True).start()
    if responder == "echo":
        sock, thread = _echo_responder(stop)
        address = sock.getsockname()
    else:
        client = FriStream(port=0, host="127.0.0.1")
        poses = [0]

        def consume() -> None:
            while not stop.is_set():
                if client.recv(0.05) is not None:
                    poses[0] += 1

        thread = threading.Thread(target=consume, daemon=True)
        thread.start()
        address = client.address
    # The controller side is this script again, in a process of its own (the robot's computer).
    cmd = [sys.executable, __file__, "--controller", responder, "--client", f"{address[0]}:{address[1]}"]
    cmd += ["--period-ms", str(period_ms), "--seconds", str(seconds)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=seconds + 60, check=True)
    result = json.loads(done.stdout)
    result["latency_ns"] = np.array(result["latency_ns"], dtype=np.int64)
    time.sleep(0.1)  # let the consumer finish the queue before counting
    stop.set()
    thread.join()
    if responder == "echo":
        sock.close()
    else:
        result["poses"] = poses[0]
        result["real_time"] = client.real_time
        client.close()
    return result


def _per_call_us(fn: Callable[[], object], seconds: float = 0.5) -> float:
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(100):
            fn()
        calls += 100
    return (time.perf_counter() - start) / calls * 1e6


def decode_costs() -> None:
    """What each monitoring message costs the client, against a bare protobuf parse."""
    data = _sample_monitoring()
    msg = fri_pb2.FRIMonitoringMessage.FromString(data)
    decoder = FriPoseDecoder()
    replier = Replier()
    cases = [
        ("protobuf parse (baseline)", lambda: fri_pb2.FRIMonitoringMessage.FromString(data)),
        ("checked decode (size, required fields, identifier)", lambda: decode(data, *_MONITORING)),
        ("reply built and encoded", lambda: replier.reply(msg)),
        ("TCP pose from the joints (FK, quaternion)", lambda: decoder.sample(msg, 0)),
        ("replay: datagram to RobotSample", lambda: decoder.decode(data, 0)),
    ]
    base = None
    print(f"Per-message cost, {len(data)}-byte monitoring message, this process")
    print("| step | µs per message | × protobuf parse | share of a 1 ms period |")
    print("|---|---|---|---|")
    for name, fn in cases:
        us = _per_call_us(fn)
        base = base or us
        print(f"| {name} | {us:.1f} | {us / base:.1f} | {us / 10:.1f} % |")


def main(seconds: float = 3.0) -> None:
    logging.getLogger("dummyarm.robot.fri.client").setLevel(logging.ERROR)  # end-of-run silence
    decode_costs()
    print()
    rows = []
    for period_ms in (1, 5):
        base = None
        for responder, loaded in (("echo", False), ("fri", False), ("echo", True), ("fri", True)):
            r = run_case(responder, period_ms, seconds, loaded)
            lat_us = r["latency_ns"] / 1000
            p50, p99, worst = np.percentile(lat_us, [50, 99, 100]) if len(lat_us) else (np.nan,) * 3
            if base is None:
                base = (p50, p99)
            name = "bare UDP echo thread" if responder == "echo" else "dummyarm FRI client"
            row = (f"{period_ms} ms", name + (", loaded" if loaded else ""), r["sent"], len(lat_us))
            row += (r["missed"], r["late"], p50, p99, worst, p50 / base[0], p99 / base[1], r["quality"])
            row += (r.get("real_time", False),)
            rows.append(row)
    granted = "granted" if any(row[-1] for row in rows) else "not granted here"
    print(f"FRI reply latency over loopback; controller and repliers ask for real-time priority ({granted})")
    header = ("period", "responder", "sent", "replies", "missed", "late", "p50 µs", "p99 µs", "max µs")
    header += ("p50 ×echo", "p99 ×echo", "quality")
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        cells = [*map(str, row[:6]), *(f"{v:.0f}" for v in row[6:9])]
        cells += [*(f"{v:.2f}" for v in row[9:11]), row[11]]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="duration of each case (s)")
    parser.add_argument("--controller", choices=["fri", "echo"], help=argparse.SUPPRESS)
    parser.add_argument("--client", help=argparse.SUPPRESS)
    parser.add_argument("--period-ms", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.controller is None:
        main(args.seconds)
    else:
        host, port = args.client.rsplit(":", 1)
        run = _fri_controller if args.controller == "fri" else _echo_controller
        real_time_priority()  # a robot controller is a real-time system
        print(json.dumps(run((host, int(port)), args.period_ms, args.seconds)))
