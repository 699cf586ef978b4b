"""Which of the controller's messages a commanding client may act on: judged one by one, at once.

The capture's timeline judges every sample too, but with a sample of look-ahead and an opening
hold, which a closed loop cannot wait for (and which would deadlock the twin's lock-step). This
judge decides on each message as it comes, by what a controller can send:

- its `sequenceCounter` advances (a repeated or older one is stale or replayed), and by no more
  than the receive time allows (more than twice the messages the send period fits, plus 10);
- its timestamp advances, and is not from the future: the host receive time minus the
  controller's stamp never falls more than `FUTURE_TOLERANCE_S` below its lowest value over the
  last `FLOOR_WINDOW_S` (a message cannot be stamped after it arrived);
- its session state follows FRI's state machine: IDLE → MONITORING_WAIT ⇄ MONITORING_READY →
  COMMANDING_WAIT → COMMANDING_ACTIVE, back to MONITORING_READY (the overlay ended), to
  MONITORING_WAIT only with a connection quality below GOOD (an abort), and IDLE from anywhere.
  Leaving COMMANDING_ACTIVE other than to MONITORING_READY (an abort, the session's end) is
  believed only from a message in its place (the counter at most 3 on, the stamp as many
  periods on, within half a period). Any other change, or those from an otherwise odd message,
  is suspect: refused until `CONFIRM_MESSAGES` messages in a row, each in its place, report
  the same state.

A refused message changes nothing here: the next one is judged against the last accepted. Only
a run of `RESTART_MESSAGES` refused messages, each in its place after the one before (a
controller restarted with its counter and clock from zero), starts the judging afresh.

A host that stalled (loaded, suspended, or identify's process group stopped with the reply
process in it) reads the datagrams queued meanwhile at once, each received late by the stall less
its own age, and loses those the socket had no room for. Receive times then say nothing of when
the messages were sent: the floor may rest on queued messages alone (a stall as the stream
starts, or longer than the window), a send period over `FUTURE_TOLERANCE_S` puts each queued
message that far below the one before, and the first message on time after lost ones jumps its
counter in no receive time. So a message read in less than half the time its stamp says it was
sent after the last accepted one, its counter on by as many periods as its stamp (within half a
period), shows the last one waited in a queue: the receive time cannot judge it, and it is not
refused for its counter's jump or for lying below the floor, which it lowers. A jump of more than
three messages is believed so only after a message itself read so (a queue drops only once full).
A controller sends no faster than its period, and a jumped clock or a flipped bit does not move
its counter with it.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.messages import Quality, SessionState, quality_name, state_name
from dummyarm.timeline.samples import read_early

_SEQ_MOD = 1 << 32
FUTURE_TOLERANCE_S = 0.02
FLOOR_WINDOW_S = 10.0
CONFIRM_MESSAGES = 5
RESTART_MESSAGES = 20  # refused messages in order among themselves: a restarted controller
# A message "one period on": its stamp within this share of a period of where the counter puts it.
PERIOD_TOLERANCE = 0.5

S = SessionState
_ALLOWED = {
    (S.IDLE, S.MONITORING_WAIT),
    (S.MONITORING_WAIT, S.MONITORING_READY),
    (S.MONITORING_READY, S.MONITORING_WAIT),
    (S.MONITORING_READY, S.COMMANDING_WAIT),
    (S.COMMANDING_WAIT, S.COMMANDING_ACTIVE),
    (S.COMMANDING_WAIT, S.MONITORING_READY),
    (S.COMMANDING_WAIT, S.MONITORING_WAIT),
    (S.COMMANDING_ACTIVE, S.MONITORING_READY),
    (S.MONITORING_WAIT, S.IDLE),
    (S.MONITORING_READY, S.IDLE),
    (S.COMMANDING_WAIT, S.IDLE),
}


@dataclass
class _Accepted:
    seq: int
    t_robot_ns: int
    t_host_ns: int
    state: int
    queued: bool  # read early after the one before (`timeline.samples.read_early`)


class FriJudge:
    """`judge(msg, t_host_ns)`: None when the message may be acted on, else why not (counted)."""

    def __init__(self, send_period_ms: int = 10) -> None:
        self.send_period_ms = send_period_ms
        self.refused: collections.Counter[str] = collections.Counter()
        self.first_refusals: list[str] = []  # the first few, said in full
        self._last: _Accepted | None = None
        self._offsets: collections.deque[tuple[int, int]] = collections.deque()  # (t_host_ns, offset)
        self._pending_state: int | None = None
        self._confirmations = 0
        self._refused_run: list[tuple[int, int]] = []  # (seq, stamp) of refused messages in order
        self._pending_last: tuple[int, int] | None = None  # the last suspect message's (seq, stamp)

    def _in_step(self, seq: int, t_robot_ns: int, prev_seq: int, prev_t_ns: int) -> bool:
        """One to three messages after (prev_seq, prev_t_ns), stamped where the counter puts it."""
        step = (seq - prev_seq) % _SEQ_MOD
        expected_ns = step * self.send_period_ms * 1_000_000
        return 1 <= step <= 3 and abs(t_robot_ns - prev_t_ns - expected_ns) <= PERIOD_TOLERANCE * expected_ns

    def _restarted(self, seq: int, t_robot_ns: int) -> bool:
        run = self._refused_run
        if run and not self._in_step(seq, t_robot_ns, *run[-1]):
            run.clear()
        run.append((seq, t_robot_ns))
        return len(run) >= RESTART_MESSAGES

    def judge(self, msg: fri_pb2.FRIMonitoringMessage, t_host_ns: int) -> str | None:
        data, info = msg.monitorData, msg.connectionInfo
        t_robot_ns = t_host_ns
        if data.HasField("timestamp"):
            t_robot_ns = data.timestamp.sec * 1_000_000_000 + data.timestamp.nanosec
        if info.HasField("sendPeriod") and 1 <= info.sendPeriod <= 100:
            self.send_period_ms = info.sendPeriod
        seq, state = msg.header.sequenceCounter, info.sessionState
        last = self._last
        refusal = None
        if last is not None:
            refusal = self._order(seq, t_robot_ns, t_host_ns, last) or self._transition(
                last, seq, t_robot_ns, state, info.quality
            )
        if refusal is not None and self._restarted(seq, t_robot_ns):
            refusal = None
            self._offsets.clear()
        if refusal is not None:
            kind, reason = refusal
            self.refused[kind] += 1
            if len(self.first_refusals) < 20:
                self.first_refusals.append(reason)
            return reason
        queued = last is not None and read_early(t_robot_ns, t_host_ns, last.t_robot_ns, last.t_host_ns)
        self._last, self._refused_run = _Accepted(seq, t_robot_ns, t_host_ns, state, queued), []
        # kept as a sliding-window minimum: an offset at or above a newer one can never be the
        # floor again, so the deque's front is the window's floor (one message's work, not 10 s's)
        offset = t_host_ns - t_robot_ns
        while self._offsets and self._offsets[-1][1] >= offset:
            self._offsets.pop()
        self._offsets.append((t_host_ns, offset))
        while self._offsets[0][0] < t_host_ns - FLOOR_WINDOW_S * 1e9:
            self._offsets.popleft()
        return None

    def _order(self, seq: int, t_robot_ns: int, t_host_ns: int, last: _Accepted) -> tuple[str, str] | None:
        step = (seq - last.seq) % _SEQ_MOD
        if step == 0 or step >= _SEQ_MOD // 2:
            return "sequence", f"sequence counter {seq} does not advance past {last.seq} (repeated or older)"
        if t_robot_ns <= last.t_robot_ns:
            return "timestamp", (
                f"controller timestamp {t_robot_ns * 1e-9:.3f} s does not advance past "
                f"{last.t_robot_ns * 1e-9:.3f} s"
            )
        if self._after_queue(step, t_robot_ns, t_host_ns, last):
            return None
        period_ns = self.send_period_ms * 1_000_000
        if step > 2 * max(t_host_ns - last.t_host_ns, 0) / period_ns + 10:
            dt_s = (t_host_ns - last.t_host_ns) * 1e-9
            return "sequence", f"sequence counter jumps by {step} in {dt_s:.3f} s"
        floor = self._offsets[0][1]
        ahead_s = (floor - (t_host_ns - t_robot_ns)) * 1e-9
        if ahead_s > FUTURE_TOLERANCE_S:
            return "timestamp", f"controller timestamp {ahead_s:.3f} s ahead of its arrival (from the future)"
        return None

    def _after_queue(self, step: int, t_robot_ns: int, t_host_ns: int, last: _Accepted) -> bool:
        """Read early after `last`, its counter on by as many periods as its stamp (a jump of
        more than 3 only after a message itself read early): `last` waited in a queue."""
        period_ns = self.send_period_ms * 1_000_000
        in_place = abs(t_robot_ns - last.t_robot_ns - step * period_ns) <= PERIOD_TOLERANCE * period_ns
        early = read_early(t_robot_ns, t_host_ns, last.t_robot_ns, last.t_host_ns)
        return in_place and (step <= 3 or last.queued) and early

    def _transition(
        self, last: _Accepted, seq: int, t_robot_ns: int, state: int, quality: int
    ) -> tuple[str, str] | None:
        if state == last.state:
            self._pending_state, self._confirmations, self._pending_last = None, 0, None
            return None
        move = (last.state, state)
        in_step = self._in_step(seq, t_robot_ns, last.seq, last.t_robot_ns)
        if move in _ALLOWED:
            return None
        # Out of COMMANDING_ACTIVE other than to MONITORING_READY: an abort (quality below GOOD) or
        # the session's end. The controller does make these, from a message in its place.
        rare = last.state == S.COMMANDING_ACTIVE and (
            state == S.IDLE or (state == S.MONITORING_WAIT and quality < Quality.GOOD)
        )
        if rare and in_step:
            return None
        prev = self._pending_last  # confirmations follow each other, each in its place
        follows = prev is not None and self._in_step(seq, t_robot_ns, *prev)
        if self._pending_state == state and follows:
            self._confirmations += 1
        else:
            self._pending_state, self._confirmations = state, 1 if in_step else 0
        self._pending_last = (seq, t_robot_ns)
        if self._confirmations >= CONFIRM_MESSAGES:  # messages in order agree: it did happen
            self._pending_state, self._confirmations, self._pending_last = None, 0, None
            return None
        return "session_state", (
            f"session {state_name(last.state)} -> {state_name(state)} (quality "
            f"{quality_name(quality)}) is not a change the controller makes from such a message"
        )
