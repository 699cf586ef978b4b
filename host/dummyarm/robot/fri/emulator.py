"""An emulated KUKA Sunrise controller: the robot side of FRI, for the twin and the tests.

It sends an FRIMonitoringMessage to the client every send period from its own FRI port (bind
it to 30200, as a Sunrise controller does, and a client that `connect()`s its socket to the
controller's address hears it), from a pluggable joint-state source, and judges the client's
replies as the controller does: a reply must carry the LBR command identifier and reflect the
sequence counter of a message it answers, and its latency - the kernel's receive time of the
reply minus the send time of the message it answers - must not exceed the send period times the
receive multiplier. The latency, not the moment this process gets round to reading the socket,
decides: a simulation that reads the socket late, or sends two messages close together after a
stall, does not make a healthy client look late. Connection quality is the fraction of on-time
replies over the last `quality_window` expected replies; a session starts POOR and with an empty
window, as after `FRISession` is opened on the robot:

- IDLE → MONITORING_WAIT on `open_session()`; → MONITORING_READY once quality is GOOD or better
  (and back to MONITORING_WAIT if it falls below GOOD);
- MONITORING_READY → COMMANDING_WAIT on `start_commanding()` (the robot application starts a
  motion with an FRI overlay); → COMMANDING_ACTIVE after `commanding_wait_cycles` consecutive
  replies whose joint command is within `start_tolerance_rad` of the interpolator's position;
- POOR quality while commanding aborts it (→ MONITORING_WAIT, counted in `stats["aborts"]`);
- `stop_commanding()` → MONITORING_READY; `close_session()` sends one IDLE message and stops.

The session's states, the judging of replies and the pacing work on the one socket under one
lock, so they stay together here; what goes on the wire (the message built from a `JointState`)
and the kernel's receive stamps are `controller_wire`'s. Run it paced to the wall clock (`start()`/`stop()`, a
thread) or step it from a simulation (`step()`, one message per call). Joint commands a client
sends while COMMANDING_ACTIVE are in `commanded_joint_position_rad` and passed to `on_command`.
"""

from __future__ import annotations

import collections
import logging
import math
import select
import socket
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dummyarm.errors import DummyarmError
from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.controller_wire import (
    JointState,
    enable_kernel_stamps,
    monitoring_message,
    quality_from_on_time,
    receive_stamped,
)
from dummyarm.robot.fri.messages import (
    DEFAULT_PORT,
    LBR_COMMAND_MESSAGE_ID,
    FriRejected,
    Quality,
    SessionState,
    decode,
    state_name,
)
from dummyarm.robot.kinematics import N_JOINTS

log = logging.getLogger(__name__)

_SEQ_MOD = 1 << 32
COMMANDING = (SessionState.COMMANDING_WAIT, SessionState.COMMANDING_ACTIVE)
# Replies to messages this far back are still recognised (as late); older ones are bad.
_ANSWERABLE_MESSAGES = 1000


@dataclass(eq=False)
class _Check:
    """One expected reply: due `deadline_ns`, come at all, answered on time, judged yet."""

    deadline_ns: int
    answered: bool = False
    closed: bool = False
    replied: bool = False


class EmulatedFriController:
    """The robot controller's end of an FRI connection, over real UDP."""

    def __init__(
        self,
        joint_source: Callable[[], JointState],
        client: tuple[str, int] = ("127.0.0.1", DEFAULT_PORT),
        send_period_ms: int = 1,
        receive_multiplier: int = 1,
        bind: tuple[str, int] = ("127.0.0.1", 0),  # loopback unless told otherwise
        clock_ns: Callable[[], int] = time.time_ns,
        client_command_mode: int = fri_pb2.JOINT_POSITION,
        quality_window: int = 50,
        commanding_wait_cycles: int = 10,
        start_tolerance_rad: float = 0.01,
        on_command: Callable[[np.ndarray], None] | None = None,
        judge_clock_ns: Callable[[], int] | None = None,
    ) -> None:
        if not 1 <= send_period_ms <= 100 or int(send_period_ms) != send_period_ms:
            raise DummyarmError(
                f"FRI send period must be a whole number of ms in 1..100; got {send_period_ms}"
            )
        if receive_multiplier < 1:
            raise DummyarmError(f"FRI receive multiplier must be 1 or more; got {receive_multiplier}")
        self.joint_source = joint_source
        self.client = client
        self.send_period_ms = int(send_period_ms)
        self.receive_multiplier = int(receive_multiplier)
        self.clock_ns = clock_ns
        self.client_command_mode = client_command_mode
        self.commanding_wait_cycles = commanding_wait_cycles
        self.start_tolerance_rad = start_tolerance_rad
        self.on_command = on_command
        # None: replies are judged on the kernel's receive stamps; a simulation in lock-step, which
        # waits for each reply before it moves on, passes its own clock (a reply then takes no time).
        self.judge_clock_ns = judge_clock_ns
        self.stats: Counter[str] = Counter()
        # Round trip from sending a monitoring message to receiving its reply, ns.
        self.reply_latency_ns: collections.deque[int] = collections.deque(maxlen=200_000)
        self.commanded_joint_position_rad: np.ndarray | None = None
        self._window: collections.deque[bool] = collections.deque(maxlen=quality_window)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind(bind)
        except OSError as e:
            self._sock.close()
            raise DummyarmError(
                f"emulated FRI controller cannot bind UDP {bind[0]}:{bind[1]} (its own FRI port): "
                f"{e.strerror}; a client listening on all addresses at that port takes it from any "
                "controller on this machine - give the client one address, or the controller another port"
            ) from None
        enable_kernel_stamps(self._sock)
        self._sock.setblocking(False)
        self.address: tuple[str, int] = self._sock.getsockname()
        self._lock = threading.RLock()
        self._state = SessionState.IDLE
        self._quality = Quality.POOR
        self._seq = 0
        self._client_seq: int | None = None
        self._ticks_in_check = 0
        self._checks: collections.deque[_Check] = collections.deque()  # not judged yet, oldest first
        self._check = _Check(0, answered=True, closed=True, replied=True)  # the latest message's
        self._consistent = 0
        # sequenceCounter -> (wall send time ns, interpolator joints, session state, its check) of
        # the messages still answerable: a reply is judged against the message it answers.
        self._sent: collections.OrderedDict[int, tuple[int, list[float], int, _Check]] = (
            collections.OrderedDict()
        )
        self._thread: threading.Thread | None = None
        self._running = threading.Event()

    # -- session events, as the robot application causes them ----------------------------------
    @property
    def session_state(self) -> int:
        return self._state

    @property
    def quality(self) -> int:
        return self._quality

    def open_session(self) -> None:
        with self._lock:
            if self._state != SessionState.IDLE:
                raise DummyarmError(f"FRI session already open ({state_name(self._state)})")
            self._window.clear()
            self._window.extend([False] * self._window.maxlen)
            self._quality = Quality.POOR
            self._ticks_in_check = 0
            self._checks.clear()
            self._set_state(SessionState.MONITORING_WAIT)

    def start_commanding(self) -> None:
        with self._lock:
            if self._state != SessionState.MONITORING_READY:
                raise DummyarmError(
                    f"FRI commanding needs MONITORING_READY (connection quality GOOD); the session is "
                    f"{state_name(self._state)}"
                )
            self._consistent = 0
            self._set_state(SessionState.COMMANDING_WAIT)

    def stop_commanding(self) -> None:
        with self._lock:
            if self._state in COMMANDING:
                good = self._quality >= Quality.GOOD
                self._set_state(SessionState.MONITORING_READY if good else SessionState.MONITORING_WAIT)

    def send_raw(self, data: bytes) -> None:
        """Send bytes from the controller's own address, as a faulty controller or a line that
        corrupts datagrams in flight would: the client takes them as the controller's (a foreign
        sender's are refused before they are read)."""
        self._sock.sendto(data, self.client)

    def close_session(self) -> None:
        """End the session: one last message reports IDLE, then the controller falls silent."""
        with self._lock:
            if self._state == SessionState.IDLE:
                return
            self._set_state(SessionState.IDLE)
            self._send_monitoring()

    def _set_state(self, state: int) -> None:
        if state != self._state:
            log.debug("emulated FRI %s -> %s", state_name(self._state), state_name(state))
            self.stats["session_transitions"] += 1
            self._state = state

    # -- one send period ------------------------------------------------------------------------
    def step(self, wait_reply_s: float = 0.0) -> None:
        """One send period: judge the replies so far, move the session, send the next message.

        `wait_reply_s` > 0 then waits that long (wall clock) for the reply, for a simulation
        that steps faster than real time and must give the client its chance to answer.
        """
        with self._lock:
            self._drain()
            if self._state == SessionState.IDLE:
                return
            self._judge_period()
            self._send_monitoring()
        if wait_reply_s > 0:
            self._wait_for_replies(time.monotonic() + wait_reply_s, until_answered=True)

    def _judge_period(self) -> None:
        """Close the expected replies that are answered or overdue, oldest first, into the window."""
        now_ns = self._judge_now_ns()
        checks = self._checks
        while checks and (checks[0].answered or checks[0].deadline_ns < now_ns):
            check = checks.popleft()
            check.closed = True
            self._window.append(check.answered)
            if not check.answered:
                self.stats["missed_replies"] += 1
        quality = quality_from_on_time(sum(self._window) / len(self._window))
        if quality != self._quality:
            self.stats["quality_transitions"] += 1
            self._quality = quality
        state = self._state
        if state == SessionState.MONITORING_WAIT and quality >= Quality.GOOD:
            self._set_state(SessionState.MONITORING_READY)
        elif state == SessionState.MONITORING_READY and quality < Quality.GOOD:
            self._set_state(SessionState.MONITORING_WAIT)
        elif state in COMMANDING and quality == Quality.POOR:
            log.warning("emulated FRI: connection quality POOR, commanding aborted")
            self.stats["aborts"] += 1
            self.commanded_joint_position_rad = None
            self._set_state(SessionState.MONITORING_WAIT)
        elif state == SessionState.COMMANDING_WAIT and self._consistent >= self.commanding_wait_cycles:
            self._set_state(SessionState.COMMANDING_ACTIVE)

    def _send_monitoring(self) -> None:
        state = (self._seq, self._client_seq or 0, self._state, self._quality)
        msg, ipo = monitoring_message(self.joint_source(), self.clock_ns, state, self._cycle_info())
        payload = msg.SerializeToString()
        sent_ns = self._judge_now_ns()
        if self._ticks_in_check % self.receive_multiplier == 0:  # one reply due per multiplier messages
            self._check = _Check(sent_ns + self.receive_multiplier * self.send_period_ms * 1_000_000)
            self._checks.append(self._check)
        self._ticks_in_check += 1
        try:
            self._sock.sendto(payload, self.client)
        except OSError as e:  # a client that is not there yet is a missed reply, not a failure
            self.stats["send_errors"] += 1
            log.debug("emulated FRI cannot send to %s:%d: %s", *self.client, e)
        self.stats["sent"] += 1
        self._sent[self._seq] = (sent_ns, ipo, self._state, self._check)
        while len(self._sent) > _ANSWERABLE_MESSAGES:
            self._sent.popitem(last=False)
        self._seq = (self._seq + 1) % _SEQ_MOD

    def _cycle_info(self) -> tuple[int, int, int]:
        return self.send_period_ms, self.receive_multiplier, self.client_command_mode

    # -- replies ----------------------------------------------------------------------------------
    def _drain(self) -> None:
        while True:
            try:
                data, arrived_ns = receive_stamped(self._sock)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP port unreachable from a closed client surfaces here
                self.stats["receive_errors"] += 1
                continue
            if self.judge_clock_ns is not None or arrived_ns is None:
                arrived_ns = self._judge_now_ns()
            self._on_reply(data, arrived_ns)

    def _judge_now_ns(self) -> int:
        """The clock replies are judged on: the kernel's (CLOCK_REALTIME), or `judge_clock_ns`."""
        return time.time_ns() if self.judge_clock_ns is None else self.judge_clock_ns()

    def _wait_for_replies(self, deadline_s: float, until_answered: bool = False) -> None:
        while True:
            remaining = deadline_s - time.monotonic()
            if remaining <= 0 or (until_answered and self._check.replied):
                return
            readable, _, _ = select.select([self._sock], [], [], remaining)
            if readable:
                with self._lock:
                    self._drain()

    def _on_reply(self, data: bytes, t_ns: int) -> None:
        try:
            cmd = decode(data, fri_pb2.FRICommandMessage, LBR_COMMAND_MESSAGE_ID)
        except FriRejected as e:
            self.stats[f"rejected_{e.kind}"] += 1
            return
        header = cmd.header
        sent = self._sent.pop(header.reflectedSequenceCounter, None)
        if sent is None:
            self.stats["bad_reflected"] += 1
            return
        if self._client_seq is not None and header.sequenceCounter != (self._client_seq + 1) % _SEQ_MOD:
            self.stats["client_seq_jumps"] += 1
        self._client_seq = header.sequenceCounter
        self.stats["replies"] += 1
        latency_ns = t_ns - sent[0]
        self.reply_latency_ns.append(latency_ns)
        check = sent[3]
        check.replied = True
        if t_ns <= check.deadline_ns and not check.closed:
            check.answered = True
        else:
            self.stats["late_replies"] += 1
        if self._state in COMMANDING and sent[2] in COMMANDING:
            self._on_command(cmd, sent[1])

    def _on_command(self, cmd: fri_pb2.FRICommandMessage, ipo: list[float]) -> None:
        if self.client_command_mode != fri_pb2.JOINT_POSITION:
            self._consistent += 1
            return
        values = list(cmd.commandData.jointPosition.value)  # checked as floats: 7 values, every cycle
        if len(values) != N_JOINTS or not all(map(math.isfinite, values)):
            self.stats["bad_commands"] += 1
            self._consistent = 0
            return
        joints = np.array(values)
        if self._state == SessionState.COMMANDING_WAIT:
            near = np.max(np.abs(joints - ipo)) <= self.start_tolerance_rad
            self._consistent = self._consistent + 1 if near else 0
            return
        self.commanded_joint_position_rad = joints
        if self.on_command is not None:
            self.on_command(joints)

    # -- paced to the wall clock ----------------------------------------------------------------
    def start(self) -> None:
        """Send every `send_period_ms` from a thread until `stop()`."""
        if self._thread is not None:
            return
        self._running.set()
        self._thread = threading.Thread(target=self._run, name="emulated-fri", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        period_s = self.send_period_ms / 1000.0
        next_s = time.monotonic()
        while self._running.is_set():
            self.step()
            next_s += period_s
            if next_s < time.monotonic() - period_s:  # fell behind (a stalled machine): resync
                self.stats["overruns"] += 1
                next_s = time.monotonic()
            self._wait_for_replies(next_s)

    def stop(self) -> None:
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def close(self) -> None:
        self.stop()
        self._sock.close()

    def __enter__(self) -> EmulatedFriController:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
