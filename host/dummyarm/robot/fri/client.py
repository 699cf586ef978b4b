"""The `fri` robot stream: a KUKA FRI client that answers the controller and yields TCP poses.

A child process (`responder`) receives each FRIMonitoringMessage and answers it at once
with an FRICommandMessage, out of reach of this process's GIL, so the reply keeps up with a 1 ms
send period (tests/bench/fri_bench.py). A thread here reads what it received, tracks the session
state and connection quality, and queues the datagram; `recv()` then turns it into a
RobotSample (forward kinematics runs on the consumer's side, off the reply path).

What the reply contains follows the vendor's client (docs/sources.md, FRI): nothing while IDLE; one reply
per `receiveMultiplier` messages; header only while monitoring; in COMMANDING_WAIT/ACTIVE the
interpolator's joint positions echoed back so a running robot application is not disturbed —
unless the host commands: `FriStream(commanding=True)` and `command_joints(q)` hand joint
positions to the reply process (`fri_responder.CommandSlot`), sent from the next reply on.
A datagram that is not a valid LBR monitoring message is counted by kind, logged once per kind,
recorded, and never answered: a real controller then sees one missed reply, not a wrong one.
Only the controller is answered and listened to: `controller="HOST[:PORT]"`, or the first valid
sender; datagrams from anyone else are counted per sender (`info["foreign_senders"]`, which
meta.json keeps), the first of each recorded raw as `fri_foreign`, and never used.
`SessionTracker` (tracker.py) keeps what the client knows of the session.
"""

from __future__ import annotations

import logging
import os
import queue
import select
import socket
import subprocess
import sys
import threading

import numpy as np

from dummyarm.errors import DummyarmError
from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.command import CommandSlot
from dummyarm.robot.fri.decoder import FriPoseDecoder
from dummyarm.robot.fri.messages import (
    DEFAULT_PORT,
    LBR_MONITORING_MESSAGE_ID,
    REJECT_KINDS,
    FriRejected,
    decode,
)
from dummyarm.robot.fri.responder import (
    RECORD_HEADER,
    REPLY_FAILED,
    REPLY_LIMITED,
    REPLY_SENT,
    VERDICT_DROPPED,
    VERDICT_FOREIGN,
    VERDICT_FOREIGN_COUNT,
    VERDICT_OK,
    VERDICT_READY,
    unpack_records,
)
from dummyarm.robot.fri.senders import FOREIGN_COUNT, parse_address
from dummyarm.robot.fri.tracker import FriStatus, SessionTracker
from dummyarm.robot.kinematics import N_JOINTS, TcpTransform
from dummyarm.robot.lbr_application import SPEED_FRACTION, speed_limit_rad_s
from dummyarm.robot.stream import RobotSample, RobotStream
from dummyarm.stream import RawRecord

log = logging.getLogger(__name__)

# A minute of datagrams at 1 kHz: enough to ride out a slow consumer without unbounded memory.
DEFAULT_QUEUE_DATAGRAMS = 60_000


class FriStream(RobotStream):
    """KUKA FRI client on UDP `host:port`; yields the TCP pose of every monitoring message.

    The socket is answered by a child process (`responder`), restarted if it ever dies;
    this process reads what it received, tracks the session and turns messages into poses.
    """

    def __init__(
        self,
        port: int = DEFAULT_PORT,
        host: str = "0.0.0.0",
        controller: str | None = None,
        tcp: TcpTransform | None = None,
        use_measured_cartesian_pose: bool = False,
        silence_timeout_s: float = 0.5,
        queue_datagrams: int = DEFAULT_QUEUE_DATAGRAMS,
        commanding: bool = False,
        speed_fraction: float = SPEED_FRACTION,
    ) -> None:
        super().__init__()
        if controller is not None:
            try:
                parse_address(controller)
            except (OSError, ValueError):
                raise DummyarmError(
                    "the FRI controller's address must be HOST or HOST:PORT (IPv4), e.g. 192.170.10.2; "
                    f"got {controller!r}"
                ) from None
        # Every reply's command moves at most this far per second (the robot application's limit).
        self.speed_limit_rad_s = speed_limit_rad_s(speed_fraction)
        # The host's joint command, shared with the reply process; None: a passive client.
        self._command = CommandSlot() if commanding else None
        self.decoder = FriPoseDecoder(tcp, use_measured_cartesian_pose)
        self.decoder.stats = self.stats  # one set of counters: samples, no_joints, ...
        self._controller = controller  # given, or the first valid sender's once it is known
        self.info = {"controller": controller, "foreign_senders": []}
        self.tracker = SessionTracker(self.stats, self.info, silence_timeout_s)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((host, port))
        except OSError as e:
            self._sock.close()
            raise DummyarmError(
                f"cannot listen for FRI on UDP {host}:{port}: {e.strerror}. Is another FRI client running, "
                "or is the address not one of this computer's?"
            ) from None
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.address: tuple[str, int] = self._sock.getsockname()
        self._queue: queue.Queue[tuple[RawRecord, fri_pb2.FRIMonitoringMessage | None]] = queue.Queue(
            queue_datagrams
        )
        self._warned: set[str] = set()
        self._stop = threading.Event()
        self._failure: str | None = None
        self._proc = self._start_responder()
        self._thread = threading.Thread(target=self._read_loop, name=f"fri-client-{port}", daemon=True)
        self._thread.start()

    # -- the responder process and what it forwards ---------------------------------------------
    def _start_responder(self) -> subprocess.Popen[bytes]:
        fd = self._sock.fileno()
        cmd = [
            sys.executable,
            "-m",
            "dummyarm.robot.fri.responder",
            str(fd),
            "--parent-pid",
            str(os.getpid()),
        ]
        if self._controller is not None:  # a restarted reply process answers the same controller only
            cmd += ["--controller", self._controller]
        fds = (fd,)
        if self._command is not None:
            limits = ",".join(repr(float(v)) for v in self.speed_limit_rad_s)
            cmd += ["--command-fd", str(self._command.fd), "--speed-limit-rad-s", limits]
            fds = (fd, self._command.fd)
        try:
            proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, pass_fds=fds)
        except OSError as e:
            self._sock.close()
            raise DummyarmError(f"cannot start the FRI reply process: {e}") from None
        # Wait for its first record, so that the client answers from the moment it exists.
        ready = select.select([proc.stdout], [], [], 30.0)[0]
        header = os.read(proc.stdout.fileno(), RECORD_HEADER.size) if ready else b""
        if len(header) != RECORD_HEADER.size or RECORD_HEADER.unpack(header)[1] != VERDICT_READY:
            proc.kill()
            proc.wait()
            self._sock.close()
            raise DummyarmError("the FRI reply process did not start (see the messages above)")
        self.real_time = bool(RECORD_HEADER.unpack(header)[2])
        if not self.real_time:
            log.info("FRI reply process runs without real-time priority (no CAP_SYS_NICE/rtprio)")
        return proc

    def _read_loop(self) -> None:
        buffer = bytearray()
        self.tracker.running()
        while not self._stop.is_set():
            out = self._proc.stdout
            readable, _, _ = select.select([out], [], [], 0.05)
            self.tracker.check_host_stall()
            if readable:
                chunk = os.read(out.fileno(), 1 << 16)
                if not chunk:
                    self._responder_died()
                    self.tracker.running()
                    buffer.clear()
                    continue
                buffer += chunk
                for record in unpack_records(buffer):
                    self._handle(*record)
            else:  # silence only with nothing left to read: a backlog is not a quiet controller
                self.tracker.check_silence()

    def _responder_died(self) -> None:
        if self._stop.is_set():
            return
        self._proc.wait()
        self._count(
            "responder_restarts", f"the FRI reply process ended (exit {self._proc.returncode}); restarted"
        )
        self._proc.stdout.close()
        try:
            self._proc = self._start_responder()
        except DummyarmError as e:  # the socket is gone with it: the stream cannot go on
            self._failure = f"FRI client stopped: {e}"
            log.error("%s", self._failure)
            self._stop.set()

    def _handle(self, t_host_ns: int, verdict: int, reply: int, addr: tuple[str, int], data: bytes) -> None:
        if verdict == VERDICT_DROPPED:
            lost = int.from_bytes(data, "little")
            self.stats["queue_overflow"] += lost - 1
            self._count("queue_overflow", f"FRI datagrams arrive faster than they are read; {lost} dropped")
            return
        if verdict == VERDICT_FOREIGN_COUNT:
            self.tracker.foreign(addr, *FOREIGN_COUNT.unpack(data))
            return
        if verdict == VERDICT_FOREIGN:  # a sender's first: recorded apart, never as robot data
            self.tracker.foreign(addr, 1, t_host_ns, t_host_ns)
            self._enqueue(RawRecord("fri_foreign", t_host_ns, data, ok=False), None)
            return
        self.stats["datagrams"] += 1
        if verdict != VERDICT_OK:
            kind = REJECT_KINDS[verdict - 1]
            self._count(f"rejected_{kind}", f"FRI datagram from {addr[0]}:{addr[1]} rejected", data)
            self._enqueue(RawRecord("fri", t_host_ns, data, ok=False), None)
            return
        if self._controller is None:  # the reply process locked onto it: so does a restarted one
            self._controller = f"{addr[0]}:{addr[1]}"
        msg = fri_pb2.FRIMonitoringMessage.FromString(data)
        if reply in (REPLY_SENT, REPLY_LIMITED):
            self.stats["replies"] += 1
            if reply == REPLY_LIMITED:
                self.stats["commands_limited"] += 1
        elif reply == REPLY_FAILED:
            self._count("send_errors", f"cannot answer the FRI controller at {addr[0]}:{addr[1]}")
        elif not msg.HasField("connectionInfo"):
            self._count("no_connection_info", "FRI message without connectionInfo: not answered")
        self.tracker.message(msg, addr, t_host_ns)
        self._enqueue(RawRecord("fri", t_host_ns, data), msg)

    def _enqueue(self, raw: RawRecord, msg: fri_pb2.FRIMonitoringMessage | None) -> None:
        try:
            self._queue.put_nowait((raw, msg))
        except queue.Full:
            self._count("queue_overflow", "FRI datagrams arrive faster than they are read; dropping")

    def _count(self, kind: str, message: str, data: bytes | None = None) -> None:
        self.stats[kind] += 1
        if kind not in self._warned:
            self._warned.add(kind)
            if data is not None:  # the first of its kind: say what was wrong with it
                try:
                    decode(data, fri_pb2.FRIMonitoringMessage, LBR_MONITORING_MESSAGE_ID)
                except FriRejected as e:
                    message = f"{message} ({e})"
            log.warning("%s (counted as %r; further ones are not logged)", message, kind)

    # -- consumer side --------------------------------------------------------------------------
    def _recv_internal(self, timeout: float | None) -> RobotSample | None:
        if self._closed:
            raise DummyarmError("the FRI stream was closed while waiting for a pose")
        if self._failure is not None and self._queue.empty():
            raise DummyarmError(self._failure)
        try:
            # Bounded wait, so a reader blocked without a timeout notices close().
            raw, msg = self._queue.get(timeout=0.1 if timeout is None else timeout)
        except queue.Empty:
            return None
        self._tap(raw)
        if msg is None:
            return None
        return self.decoder.sample(msg, raw.t_host_ns)

    def command_joints(self, joints_rad: np.ndarray | None) -> None:
        """Command these joint positions (rad) while the session commands; None: echo the interpolator."""
        if self._command is None:
            raise DummyarmError("this FRI client was opened without commanding=True")
        if joints_rad is None:
            self._command.write(None)
            return
        q = np.asarray(joints_rad, dtype=float)
        if q.shape != (N_JOINTS,) or not np.all(np.isfinite(q)):
            raise DummyarmError(f"a joint command needs {N_JOINTS} finite angles; got {q.tolist()}")
        self._command.write(q.tolist())

    @property
    def silence_timeout_s(self) -> float:
        return self.tracker.silence_timeout_s

    @silence_timeout_s.setter
    def silence_timeout_s(self, value: float) -> None:
        self.tracker.silence_timeout_s = value

    def status(self) -> FriStatus:
        return self.tracker.status()

    def close(self) -> None:
        if self._closed:
            return
        super().close()
        self._stop.set()
        self._thread.join(timeout=1.0)
        if self._failure is None:
            self._proc.terminate()
            try:
                self._proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
            self._proc.stdout.close()
            self._sock.close()
            if self._command is not None:
                self._command.close()
