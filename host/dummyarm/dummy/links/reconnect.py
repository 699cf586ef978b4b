"""After the port is reopened: did the device keep running, or restart unseen?

The link asks with PINGs and holds samples back until a PONG answers: if the device's clock ran
on, seq tells the loss exactly (`SampleAssembler.continues_run`); without an answer the samples
are delivered, and the reconnect counted as unverified.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from dummyarm.dummy.protocol import Sample

# A reconnect's PING is repeated this often, this many times (a Mega resetting on the open
# ignores the line for about a second), before the samples held for its answer are let go.
RECONNECT_PING_INTERVAL_S = 0.5
RECONNECT_PINGS = 6


@dataclass
class ReconnectCheck:
    """After the port is reopened: is this still the run of the last sample, or did the device
    restart unseen? Asked with PINGs; samples are held back until the PONG answers."""

    info_seq: int
    ping_sent_ns: dict[int, int] = field(default_factory=dict)  # PING seq -> host send time
    next_ping_s: float = 0.0  # time.monotonic() of the next PING if none was answered
    held: list[tuple[int, Sample, int]] = field(default_factory=list)  # (seq, frame, t_host_ns)
