"""The judge behind a host that stalled: the controller's datagrams of the stall read at once.

Arrival times are fed, not measured. The controller sends every period; each datagram arrives
0.3 ms (plus seeded jitter) later. While the reader is stalled they queue in its socket, as many
as the socket has room for (the rest are lost), and when it resumes it takes the queue at 50 us a
datagram and then each as it comes. Nothing the controller sent is implausible, so the judge may
refuse only what is: one stamp with a flipped bit (+134 ms), read on time 1 s after the stall.
"""

from __future__ import annotations

import numpy as np
import pytest
from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.judge import FLOOR_WINDOW_S, FriJudge

from tests.support.robot_helpers import valid_monitoring

T0_NS = 5_000_000_000  # the controller's clock at seq 0
HOST0_NS = 90_000_000_000  # the host's clock as seq 0 is sent
READ_NS = 50_000  # the reader's time per datagram as it drains a queue
FLIPPED_NS = 1 << 27  # a stamp's bit 27 flipped: 134 ms on


def message(seq: int, period_ms: int, flipped: bool = False) -> fri_pb2.FRIMonitoringMessage:
    msg = fri_pb2.FRIMonitoringMessage.FromString(valid_monitoring(seq=seq))
    t = T0_NS + seq * period_ms * 1_000_000 + (FLIPPED_NS if flipped else 0)
    msg.monitorData.timestamp.sec, msg.monitorData.timestamp.nanosec = divmod(t, 1_000_000_000)
    msg.connectionInfo.sendPeriod = period_ms
    return msg


def reads(
    seconds: float, period_ms: int, stall_at_s: float, stall_s: float, room: int | None, seed: int = 0
) -> list[tuple[int, int]]:
    """(seq, host receive ns) of what the reader gets, in order; `room`: the datagrams the
    socket holds (None: all of them)."""
    rng = np.random.default_rng(seed)
    period_ns = period_ms * 1_000_000
    stall_ns, resume_ns = round(stall_at_s * 1e9), round((stall_at_s + stall_s) * 1e9)
    out, queued, free_ns = [], [], 0  # free_ns: when the reader can take the next datagram
    for seq in range(round(seconds * 1e3 / period_ms)):
        arrive_ns = seq * period_ns + 300_000 + round(rng.exponential(200_000))
        if stall_ns <= arrive_ns < resume_ns:
            if room is None or len(queued) < room:
                queued.append(seq)
            continue
        for q in queued:  # the reader resumed: it drains the queue first
            free_ns = max(free_ns, resume_ns)
            out.append((q, HOST0_NS + free_ns))
            free_ns += READ_NS
        queued = []
        free_ns = max(free_ns, arrive_ns)
        out.append((seq, HOST0_NS + free_ns))
        free_ns += READ_NS
    return out


# a stall of 3 s as the stream starts (the reader not yet reading), soon after, later; and longer
# than the floor's window
STALLS = [(0.0, 3.0), (0.4, 3.0), (1.5, 3.0), (6.0, 3.0), (20.0, 3.0)]
STALLS += [(0.0, FLOOR_WINDOW_S + 2), (6.0, FLOOR_WINDOW_S + 2)]


@pytest.mark.parametrize("period_ms", [1, 10, 50])
@pytest.mark.parametrize("room_s", [None, 1.0])
@pytest.mark.parametrize(("stall_at_s", "stall_s"), STALLS)
def test_a_backlog_after_a_stall_is_judged_as_the_controller_sent_it(period_ms, room_s, stall_at_s, stall_s):
    # room_s: the socket holds this long of datagrams, the rest are lost (1 s: the client's 2 MiB
    # holds 1 638 of 235 bytes, 1.6 s at 1 ms; Linux's default limit of 416 KiB, 3.3 s at 10 ms)
    room = None if room_s is None else round(room_s * 1e3 / period_ms)
    got = reads(stall_at_s + stall_s + 4.0, period_ms, stall_at_s, stall_s, room)
    flipped = next(seq for seq, h in got if h - HOST0_NS >= (stall_at_s + stall_s + 1.0) * 1e9)
    judge = FriJudge()
    refused = {
        seq: why
        for seq, h in got
        if (why := judge.judge(message(seq, period_ms, flipped=seq == flipped), h)) is not None
    }
    assert list(refused) == [flipped], dict(list(refused.items())[:3])
    assert "from the future" in refused[flipped]
    assert judge.refused == {"timestamp": 1}
