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
import time
from dataclasses import dataclass

import numpy as np

from dummyarm.errors import DummyarmError
from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.decoder import FriPoseDecoder
from dummyarm.robot.fri.messages import (
    DEFAULT_PORT,
    LBR_MONITORING_MESSAGE_ID,
    REJECT_KINDS,
    FriRejected,
    SessionState,
    decode,
    quality_name,
    state_name,
)
from dummyarm.robot.fri.responder import (
    RECORD_HEADER,
    REPLY_FAILED,
    REPLY_SENT,
    VERDICT_DROPPED,
    VERDICT_FOREIGN,
    VERDICT_OK,
    VERDICT_READY,
    CommandSlot,
    unpack_records,
)
from dummyarm.robot.kinematics import N_JOINTS, TcpTransform
from dummyarm.robot.stream import RobotSample, RobotStream
from dummyarm.stream import RawRecord

log = logging.getLogger(__name__)

_SEQ_MOD = 1 << 32
# A minute of datagrams at 1 kHz: enough to ride out a slow consumer without unbounded memory.
DEFAULT_QUEUE_DATAGRAMS = 60_000


@dataclass(frozen=True)
class FriStatus:
    """The session as this client last saw it."""

    session_state: str  # FRISessionState name, "NONE" before the first message
    quality: str  # FRIConnectionQuality name reported by the controller
    send_period_ms: int | None
    receive_multiplier: int
    silent: bool  # True while the controller has not sent for `silence_timeout_s`
    last_datagram_age_s: float | None
    controller: tuple[str, int] | None  # address the last valid message came from


class FriStream(RobotStream):
    """KUKA FRI client on UDP `host:port`; yields the TCP pose of every monitoring message.

    The socket is answered by a child process (`responder`), restarted if it ever dies;
    this process reads what it received, tracks the session and turns messages into poses.
    """

    def __init__(
        self,
        port: int = DEFAULT_PORT,
        host: str = "0.0.0.0",
        controller_host: str | None = None,
        tcp: TcpTransform | None = None,
        use_measured_cartesian_pose: bool = False,
        silence_timeout_s: float = 0.5,
        queue_datagrams: int = DEFAULT_QUEUE_DATAGRAMS,
        commanding: bool = False,
    ) -> None:
        super().__init__()
        # The host's joint command, shared with the reply process; None: a passive client.
        self._command = CommandSlot() if commanding else None
        self.decoder = FriPoseDecoder(tcp, use_measured_cartesian_pose)
        self.decoder.stats = self.stats  # one set of counters: samples, no_joints, ...
        self.silence_timeout_s = silence_timeout_s
        self._controller_host = controller_host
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
        self._last_rx_seq: int | None = None
        self._state: int | None = None
        self._quality: int | None = None
        self._send_period_ms: int | None = None
        self._multiplier = 1
        self._last_rx_s: float | None = None
        self._silent = False
        self._controller: tuple[str, int] | None = None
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
        if self._controller_host is not None:
            cmd += ["--controller-host", self._controller_host]
        fds = (fd,)
        if self._command is not None:
            cmd += ["--command-fd", str(self._command.fd)]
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
        while not self._stop.is_set():
            out = self._proc.stdout
            readable, _, _ = select.select([out], [], [], 0.05)
            if readable:
                chunk = os.read(out.fileno(), 1 << 16)
                if not chunk:
                    self._responder_died()
                    buffer.clear()
                    continue
                buffer += chunk
                for record in unpack_records(buffer):
                    self._handle(*record)
            self._check_silence()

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
        self.stats["datagrams"] += 1
        if verdict != VERDICT_OK:
            if verdict == VERDICT_FOREIGN:
                self._count(
                    "foreign_sender", f"datagram from {addr[0]}, not the controller {self._controller_host}"
                )
            else:
                kind = REJECT_KINDS[verdict - 1]
                self._count(f"rejected_{kind}", f"FRI datagram from {addr[0]}:{addr[1]} rejected", data)
            self._enqueue(RawRecord("fri", t_host_ns, data, ok=False), None)
            return
        msg = fri_pb2.FRIMonitoringMessage.FromString(data)
        if reply == REPLY_SENT:
            self.stats["replies"] += 1
        elif reply == REPLY_FAILED:
            self._count("send_errors", f"cannot answer the FRI controller at {addr[0]}:{addr[1]}")
        elif not msg.HasField("connectionInfo"):
            self._count("no_connection_info", "FRI message without connectionInfo: not answered")
        self._track(msg, addr, t_host_ns)
        self._enqueue(RawRecord("fri", t_host_ns, data), msg)

    def _track(self, msg: fri_pb2.FRIMonitoringMessage, addr: tuple[str, int], t_host_ns: int) -> None:
        since_s = None if self._last_rx_s is None else t_host_ns / 1e9 - self._last_rx_s
        self._last_rx_s = t_host_ns / 1e9
        self._controller = addr
        if self._silent:
            self._silent = False
            log.info("FRI controller at %s:%d is sending again", *addr)
        seq = msg.header.sequenceCounter
        if self._last_rx_seq is not None and self._state != SessionState.IDLE:
            skipped = (seq - self._last_rx_seq - 1) % _SEQ_MOD
            # Loss is judged against the receive time: more skipped than could have been sent
            # since the last datagram is not loss but a counter from elsewhere (a stale or
            # corrupted datagram, a restarted controller). Which datagrams are kept is the
            # capture's timeline's call; these counters only describe the wire.
            period_s = (self._send_period_ms or 1) / 1000
            if skipped >= _SEQ_MOD // 2:
                self.stats["seq_out_of_order"] += 1
            elif since_s is not None and skipped > 2 * since_s / period_s + 10:
                self.stats["seq_implausible"] += 1
            elif skipped:
                self.stats["seq_lost"] += skipped
        self._last_rx_seq = seq
        if not msg.HasField("connectionInfo"):
            return
        info = msg.connectionInfo
        if info.sessionState != self._state:
            if self._state is not None:
                self.stats["session_transitions"] += 1
                log.info("FRI session %s -> %s", state_name(self._state), state_name(info.sessionState))
            self._state = info.sessionState
        if info.quality != self._quality:
            if self._quality is not None:
                self.stats["quality_transitions"] += 1
            self._quality = info.quality
        self._send_period_ms = info.sendPeriod if info.HasField("sendPeriod") else None
        self._multiplier = max(1, info.receiveMultiplier)

    def _check_silence(self) -> None:
        if self._silent or self._last_rx_s is None:
            return
        age_s = time.monotonic() - self._last_rx_s
        if age_s > self.silence_timeout_s:
            self._silent = True
            self.stats["silences"] += 1
            log.warning(
                "FRI controller stopped sending %.2f s ago (session was %s); still listening",
                age_s,
                state_name(self._state) if self._state is not None else "NONE",
            )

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

    def status(self) -> FriStatus:
        age = None if self._last_rx_s is None else time.monotonic() - self._last_rx_s
        return FriStatus(
            session_state="NONE" if self._state is None else state_name(self._state),
            quality="NONE" if self._quality is None else quality_name(self._quality),
            send_period_ms=self._send_period_ms,
            receive_multiplier=self._multiplier,
            silent=self._silent,
            last_datagram_age_s=age,
            controller=self._controller,
        )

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
