"""What an FRI client knows of its session: the controller's state and quality, losses, silences,
its own stalls, and who else sent datagrams.

`FriStream` feeds it every record its reply process hands on (`message`, `foreign`) and asks it,
between reads, whether the controller has gone quiet (`check_silence`) or this process itself
did not run (`check_host_stall`). Which side stalled is told apart by the reply process's own
receive stamps: it keeps running when this process is stopped, so datagrams received during a
gap of this process's mean the host stalled, none the controller did.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any

from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.messages import SessionState, quality_name, state_name

log = logging.getLogger(__name__)

_SEQ_MOD = 1 << 32
HOST_STALL_S = 0.5  # this process not running for longer than this is reported as a stall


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
    host_stall_s: float | None = None  # the last stall of this process, when there was one


def _address(addr: tuple[str, int]) -> str:
    return f"{addr[0]}:{addr[1]}"


class SessionTracker:
    """The client's view of the session, its counters in `stats` and the facts meta.json keeps in `info`."""

    def __init__(self, stats: Counter[str], info: dict[str, Any], silence_timeout_s: float) -> None:
        self.stats, self.info = stats, info
        self.silence_timeout_s = silence_timeout_s
        self.state: int | None = None
        self.quality: int | None = None
        self.send_period_ms: int | None = None
        self.multiplier = 1
        self.controller: tuple[str, int] | None = None
        self.last_rx_s: float | None = None
        self.silent = False
        self.host_stall_s: float | None = None
        self._last_seq: int | None = None
        self._foreign: dict[str, dict[str, Any]] = {}
        self._last_run_s = time.monotonic()

    # -- records from the reply process -----------------------------------------------------------
    def message(self, msg: fri_pb2.FRIMonitoringMessage, addr: tuple[str, int], t_host_ns: int) -> None:
        since_s = None if self.last_rx_s is None else t_host_ns / 1e9 - self.last_rx_s
        self.last_rx_s = t_host_ns / 1e9
        if self.controller != addr:
            self.controller = addr
            self.info["controller"] = _address(addr)  # one key, replaced whole: meta.json reads it
        if self.silent:
            self.silent = False
            log.info("FRI controller at %s:%d is sending again", *addr)
        self._sequence(msg.header.sequenceCounter, since_s)
        if not msg.HasField("connectionInfo"):
            return
        info = msg.connectionInfo
        if info.sessionState != self.state:
            if self.state is not None:
                self.stats["session_transitions"] += 1
                log.info("FRI session %s -> %s", state_name(self.state), state_name(info.sessionState))
            self.state = info.sessionState
        if info.quality != self.quality:
            if self.quality is not None:
                self.stats["quality_transitions"] += 1
            self.quality = info.quality
        self.send_period_ms = info.sendPeriod if info.HasField("sendPeriod") else None
        self.multiplier = max(1, info.receiveMultiplier)

    def _sequence(self, seq: int, since_s: float | None) -> None:
        if self._last_seq is not None and self.state != SessionState.IDLE:
            skipped = (seq - self._last_seq - 1) % _SEQ_MOD
            # Loss is judged against the receive time: more skipped than could have been sent
            # since the last datagram is not loss but a counter from elsewhere (a stale or
            # corrupted datagram, a restarted controller). Which datagrams are acted on is the
            # judge's call (`judge.FriJudge`); these counters only describe the wire.
            period_s = (self.send_period_ms or 1) / 1000
            if skipped >= _SEQ_MOD // 2:
                self.stats["seq_out_of_order"] += 1
            elif since_s is not None and skipped > 2 * since_s / period_s + 10:
                self.stats["seq_implausible"] += 1
            elif skipped:
                self.stats["seq_lost"] += skipped
        self._last_seq = seq

    def foreign(self, addr: tuple[str, int], count: int, first_ns: int, last_ns: int) -> None:
        """A sender other than the controller: its datagrams so far, never answered nor decoded."""
        key = _address(addr)
        known = self._foreign.get(key)
        new = count - (known["count"] if known else 0)
        self.stats["foreign_sender"] += max(new, 0)
        if known is None:
            log.warning(
                "FRI datagrams from %s, not the controller%s: not answered, not used (counted; "
                "further senders are not logged)"
                if not self._foreign
                else "FRI datagrams from %s too%s",
                key,
                f" {self.info['controller']}" if self.info.get("controller") else "",
            )
        self._foreign[key] = {
            "sender": key,
            "count": count,
            "first_host_ns": first_ns,
            "last_host_ns": last_ns,
        }
        self.info["foreign_senders"] = list(self._foreign.values())  # replaced whole, as above

    # -- between reads ----------------------------------------------------------------------------
    def running(self) -> None:
        """The reader runs from now (its start, or a reply process restarted): no stall until then."""
        self._last_run_s = time.monotonic()

    def check_host_stall(self) -> float | None:
        """The time this process did not run since the last call, when that was a stall (else None)."""
        now = time.monotonic()
        gap_s, self._last_run_s = now - self._last_run_s, now
        if gap_s <= HOST_STALL_S:
            return None
        self.host_stall_s = gap_s
        self.stats["host_stalls"] += 1
        log.warning(
            "the host stalled for %.1f s (this process read no FRI message meanwhile; the FRI reply "
            "process kept answering the controller with the last command)",
            gap_s,
        )
        return gap_s

    def check_silence(self) -> None:
        """Called only with nothing left to read: the controller has sent nothing for a while."""
        if self.silent or self.last_rx_s is None:
            return
        age_s = time.monotonic() - self.last_rx_s
        if age_s > self.silence_timeout_s:
            self.silent = True
            self.stats["silences"] += 1
            log.warning(
                "FRI controller stopped sending %.2f s ago (session was %s); still listening",
                age_s,
                state_name(self.state) if self.state is not None else "NONE",
            )

    def status(self) -> FriStatus:
        age = None if self.last_rx_s is None else time.monotonic() - self.last_rx_s
        return FriStatus(
            session_state="NONE" if self.state is None else state_name(self.state),
            quality="NONE" if self.quality is None else quality_name(self.quality),
            send_period_ms=self.send_period_ms,
            receive_multiplier=self.multiplier,
            silent=self.silent,
            last_datagram_age_s=age,
            controller=self.controller,
            host_stall_s=self.host_stall_s,
        )
