"""Aborts of whole FRI sessions against `twin serve`, with a client that echoes the interpolator.

Each session is what `dummyarm twin serve` runs for a lab tool, on the wall clock: the session
opens (MONITORING_WAIT), the client's replies bring it to MONITORING_READY, the twin's
identification motion runs under COMMANDING_ACTIVE while the client echoes
ipoData.jointPosition (as KUKA's default client does), and the session closes (IDLE). The client
is a process of its own at the FRI clients' low real-time priority, as the host's reply process
is (tests/support/fri_connected_client.py, its socket connected to the controller's FRI port). A
healthy loopback session must never see commanding aborted for POOR quality. Printed per session:
the controller's reply latency (p50, p99, max), replies it judged missed or late, and aborts.

    python tests/bench/fri_session_bench.py [--sessions 20] [--period-ms 10] [--unconnected]
                                            [--thread-client]

`--unconnected` answers any sender (for a controller that sends from an ephemeral port);
`--thread-client` runs the client as a thread of the bench's process instead, where it waits for
the GIL while the simulation loop computes.
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import dummyarm.robot.fri.emulator as fri_module
import numpy as np
from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.messages import LBR_COMMAND_MESSAGE_ID, SessionState, state_name
from dummyarm.twin.bench import BenchOptions
from dummyarm.twin.serve import serve

CLIENT = Path(__file__).resolve().parents[1] / "support" / "fri_connected_client.py"
CLIENT_ADDR = ("127.0.0.1", 30211)
CONTROLLER_ADDR = ("127.0.0.2", 30200)
CONTROLLERS: list = []


EMULATOR = fri_module.EmulatedFriController


class _Recorded(EMULATOR):
    """The emulated controller, kept for its statistics after serve() closed it."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        CONTROLLERS.append(self)


def _text(address: tuple[str, int]) -> str:
    return f"{address[0]}:{address[1]}"


class _ThreadClient:
    """The same echoing client as a thread of this process (it waits for the GIL)."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(CLIENT_ADDR)
        self.sock.settimeout(0.2)
        self.states: list[int] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        seq = 0
        while not self.stop.is_set():
            try:
                data, sender = self.sock.recvfrom(2048)
            except TimeoutError:
                continue
            msg = fri_pb2.FRIMonitoringMessage.FromString(data)
            state = msg.connectionInfo.sessionState
            self.states.append(state)
            if state == SessionState.IDLE:
                continue
            seq += 1
            cmd = fri_pb2.FRICommandMessage()
            cmd.header.messageIdentifier = LBR_COMMAND_MESSAGE_ID
            cmd.header.sequenceCounter = seq
            cmd.header.reflectedSequenceCounter = msg.header.sequenceCounter
            if state in (SessionState.COMMANDING_WAIT, SessionState.COMMANDING_ACTIVE):
                cmd.commandData.jointPosition.value.extend(msg.ipoData.jointPosition.value)
            self.sock.sendto(cmd.SerializeToString(), sender)

    def close(self) -> list[int]:
        self.stop.set()
        self.thread.join(2)
        self.sock.close()
        return self.states


def session(period_ms: int, connected: bool, in_process: bool, out: Path) -> dict:
    kwargs = {"fri_local": CONTROLLER_ADDR} if connected else {}
    options = BenchOptions(fri_send_period_ms=period_ms)
    if in_process:
        thread_client = _ThreadClient()
        try:
            t0 = time.monotonic()
            serve(300.0, 200.0, options, CLIENT_ADDR, lambda s: None, speed_fraction=1.0, **kwargs)
            wall = time.monotonic() - t0
        finally:
            states = thread_client.close()
    else:
        cmd = [sys.executable, str(CLIENT), "--bind", _text(CLIENT_ADDR), "--out", str(out)]
        if connected:
            cmd += ["--controller", _text(CONTROLLER_ADDR)]
        client = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
        try:
            assert client.stdout is not None and client.stdout.readline().strip() == "listening"
            t0 = time.monotonic()
            serve(300.0, 200.0, options, CLIENT_ADDR, lambda s: None, speed_fraction=1.0, **kwargs)
            wall = time.monotonic() - t0
            client.wait(timeout=30)
        finally:
            client.kill()
        states = json.loads(out.read_text(encoding="utf-8"))["states"]
    fri = CONTROLLERS.pop()
    latency_ms = np.array(fri.reply_latency_ns, float) / 1e6
    return {
        "wall_s": wall,
        "states": [state_name(s) for s in dict.fromkeys(states)],
        "active": sum(s == SessionState.COMMANDING_ACTIVE for s in states),
        "aborts": fri.stats["aborts"],
        "missed": fri.stats["missed_replies"],
        "late": fri.stats["late_replies"],
        "p50": float(np.percentile(latency_ms, 50)),
        "p99": float(np.percentile(latency_ms, 99)),
        "max": float(latency_ms.max()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=20)
    parser.add_argument("--period-ms", type=int, default=10)
    parser.add_argument("--unconnected", action="store_true")
    parser.add_argument("--thread-client", action="store_true", help="the client as a thread of this process")
    args = parser.parse_args(sys.argv[1:] if __name__ == "__main__" else [])
    print(f"{args.sessions} sessions against twin serve at {args.period_ms} ms, echoing client on loopback")
    print(f"{'#':>3s} {'wall s':>7s} {'active msgs':>11s} {'missed':>6s} {'late':>5s} "
          f"{'p50 ms':>7s} {'p99 ms':>7s} {'max ms':>7s} {'aborts':>6s}  states")  # fmt: skip
    aborts = 0
    fri_module.EmulatedFriController = _Recorded  # serve() opens it; put back below
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for i in range(args.sessions):
                r = session(
                    args.period_ms, not args.unconnected, args.thread_client, Path(tmp) / f"s{i}.json"
                )
                aborts += r["aborts"]
                states = " > ".join(r["states"])
                print(
                    f"{i + 1:3d} {r['wall_s']:7.1f} {r['active']:11d} {r['missed']:6d} {r['late']:5d} "
                    f"{r['p50']:7.2f} {r['p99']:7.2f} {r['max']:7.2f} {r['aborts']:6d}  {states}",
                    flush=True,
                )
    finally:
        fri_module.EmulatedFriController = EMULATOR
    print(f"aborts: {aborts} in {args.sessions} sessions (target 0)")


if __name__ == "__main__":
    main()
