"""Who may talk to the FRI client: the controller's address, and a tally of everyone else.

A Sunrise controller sends from one address and port for the whole session; a datagram from
any other sender is not the robot, whatever it contains. `SenderLock` holds the controller's
address (given, or the first valid sender's); `ForeignSenders` counts the rest per sender, so the
reply process can drop them before decoding and report them in a few records.
Standard library only: the reply process imports it.
"""

from __future__ import annotations

import socket
import struct

FOREIGN_COUNT = struct.Struct("<QQQ")  # count, first and last receive time (monotonic ns)
FOREIGN_REPORT_S = 0.5
MAX_FOREIGN_SENDERS = 1000  # distinct senders tracked; further ones are counted under 0.0.0.0:0
OTHERS = ("0.0.0.0", 0)


def parse_address(text: str) -> tuple[str, int | None]:
    """HOST or HOST:PORT (an IPv4 address; the port 1..65535)."""
    host, _, port = text.partition(":")
    socket.inet_aton(host)  # OSError for anything but a dotted IPv4 address
    if not port:
        return host, None
    number = int(port)
    if not 1 <= number <= 65535:
        raise ValueError(f"port {number} is not in 1..65535")
    return host, number


class SenderLock:
    """Who the controller is: `host` (and `port`) when given, else the first valid sender, for good."""

    def __init__(self, host: str | None = None, port: int | None = None) -> None:
        self.host, self.port = host, port

    @property
    def locked(self) -> bool:
        return self.host is not None and self.port is not None

    def admits(self, addr: tuple[str, int]) -> bool:
        return (self.host is None or addr[0] == self.host) and (self.port is None or addr[1] == self.port)

    def lock(self, addr: tuple[str, int]) -> None:
        self.host, self.port = addr


class ForeignSenders:
    """Datagrams from anyone but the controller, per sender: count, first and last receive time."""

    def __init__(self) -> None:
        self.senders: dict[tuple[str, int], list[int]] = {}  # addr -> [count, first_ns, last_ns, reported]
        self._next_report_ns = 0

    def note(self, addr: tuple[str, int], t_ns: int) -> bool:
        """Count one; True for a sender's first datagram (which the parent records whole)."""
        if addr not in self.senders and len(self.senders) >= MAX_FOREIGN_SENDERS:
            addr = OTHERS
        entry = self.senders.get(addr)
        if entry is None:
            self.senders[addr] = [1, t_ns, t_ns, 1]
            return True
        entry[0] += 1
        entry[2] = t_ns
        return False

    def due(self, t_ns: int) -> list[tuple[tuple[str, int], bytes]]:
        """(sender, FOREIGN_COUNT) for the senders whose count changed, at most every FOREIGN_REPORT_S."""
        if t_ns < self._next_report_ns:
            return []
        self._next_report_ns = t_ns + int(FOREIGN_REPORT_S * 1e9)
        out = []
        for addr, entry in self.senders.items():
            if entry[0] != entry[3]:
                entry[3] = entry[0]
                out.append((addr, FOREIGN_COUNT.pack(*entry[:3])))
        return out
