"""The dummy on a serial port (pyserial): the `serial` source of dummy.link.DUMMY_SOURCES.

A reader thread owns the port: it decodes every chunk, hands every frame to `raw_tap` (rejected
ones with ok=False), queues samples, matches command answers to their requests by seq, and when
the port vanishes (cable pulled) keeps reopening it until it comes back, without ending the
session. Lost samples are counted from seq gaps, never filled in.

Over 300 lines on purpose: the reader thread, its reconnect judgement and request() share one
port and one order of frames, and split further they would be one class spread over files. The
parts that stand alone are beside it: port (opening), replies (matching answers to requests),
reconnect (the check's state), commands (the plain command API).
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from typing import Literal, TypeVar

import serial

from dummyarm import clock
from dummyarm.dummy.link import DummyLink, DummySample, PingResult
from dummyarm.dummy.links.commands import DummyCommands
from dummyarm.dummy.links.port import BAUD, open_port
from dummyarm.dummy.links.reconnect import RECONNECT_PING_INTERVAL_S, RECONNECT_PINGS, ReconnectCheck
from dummyarm.dummy.links.replies import ReplyMatcher, checked
from dummyarm.dummy.links.samples import SampleAssembler
from dummyarm.dummy.protocol import (
    Accepted,
    Ack,
    Deframer,
    Discarded,
    Error,
    Frame,
    GetInfo,
    Info,
    Ping,
    Pong,
    Sample,
    Start,
    Stop,
    encode,
    type_name,
)
from dummyarm.errors import DummyarmError
from dummyarm.stream import RawRecord

F = TypeVar("F", bound=Frame)


LinkState = Literal["connected", "disconnected", "closed"]


class SerialDummyLink(DummyCommands, DummyLink):
    """Samples from the dummy on `port`, commands to it, and reconnection after unplugging.

    `stats` counts samples, gaps, lost_samples, rx_bytes, rejected frames (and one entry per error code,
    e.g. BAD_CRC), discarded_bytes (a fragment at connect), device_errors (unsolicited ERROR
    frames), samples the firmware cannot send (impossible_adc_bits, impossible_counts: refused,
    `dummyarm.dummy.protocol.plausible`), seq_discontinuities (seq jumps longer than the time
    since the last sample allows: not counted as loss), device_resets, device_changed (another
    id after a reconnect), timeouts, disconnects, reconnects and reconnects_unverified (no PONG
    to tell a restart from a gap).

    After a reconnect, seq is the truth about loss only if the device kept running: its boot
    INFO is sent while the port is closed and lost. So the link PINGs it and holds the samples
    back until the PONG shows whether its clock ran on (`SampleAssembler.continues_run`).
    `state` (`LinkState`) says whether the port is open now: "connected", "disconnected" while it
    waits for the device to come back, "closed" after `close()`.
    """

    supports_ping = True
    supports_stored_calibration = True

    def __init__(
        self,
        port: str,
        *,
        baudrate: int = BAUD,
        handshake: bool = True,
        handshake_timeout_s: float = 3.0,
        reply_timeout_s: float = 1.0,
        reconnect_interval_s: float = 0.2,
    ) -> None:
        super().__init__()
        self.port = port
        self.baudrate = baudrate
        self.reply_timeout_s = reply_timeout_s
        self.reconnect_interval_s = reconnect_interval_s
        self.info: Info | None = None
        self._renaming = False  # SET_DEVICE_ID in flight: a new id is expected
        self._deframer = Deframer(mid_stream=True)
        self._assembler = SampleAssembler(self.stats)
        self._samples: queue.SimpleQueue[DummySample] = queue.SimpleQueue()
        self._replies = ReplyMatcher()
        self._paused = False  # a STOP was acknowledged and no START since
        self._stop = threading.Event()
        self._check: ReconnectCheck | None = None  # owned by the reader thread
        self._port: serial.Serial | None = open_port(port, baudrate)
        self._port.reset_input_buffer()  # stale bytes would carry stale receive times
        self.state: LinkState = "connected"
        self._reader = threading.Thread(target=self._read_loop, daemon=True, name=f"dummy-link {port}")
        self._reader.start()
        if handshake:
            self._handshake(handshake_timeout_s)

    def _handshake(self, timeout_s: float) -> None:
        """GET_INFO until answered. Opening a Mega's port resets it (DTR), and its bootloader
        ignores the line for about a second, so one request is not enough: ask again every
        half second, and take the boot INFO as the answer if it comes first."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.info = self.request(GetInfo(), Info, timeout_s=min(0.5, self.reply_timeout_s))[0]
                return
            except DummyarmError as e:
                if self.info is not None:
                    return  # the boot INFO arrived meanwhile
                if time.monotonic() >= deadline:
                    self.close()
                    raise DummyarmError(
                        f"{self.port} opened, but no dummy answered GET_INFO within {timeout_s:g} s ({e}); "
                        f"is this the dummy, at {self.baudrate} baud, with the dummyarm firmware?"
                    ) from None

    # ---- samples ----

    def _recv_internal(self, timeout: float | None) -> DummySample | None:
        try:
            return self._samples.get(timeout=timeout)
        except queue.Empty:
            return None

    # ---- the reader thread ----

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            port = self._port
            if port is None:
                self._try_reconnect()
                continue
            if self._check is not None and time.monotonic() >= self._check.next_ping_s:
                self._ping_for_check()
            try:
                data = port.read(port.in_waiting or 1)
            except (serial.SerialException, OSError, TypeError, AttributeError):
                # TypeError/AttributeError: pyserial racing our own close() of the port.
                if not self._stop.is_set():
                    self._disconnected()
                continue
            if data:
                self._handle(data, clock.now_ns())
                self.stats["rx_bytes"] += len(data)  # after handling: a lock-step bench waits on it
        self._end_check(verified=False)  # closed: samples still held are delivered, unverified

    def _handle(self, data: bytes, t_host_ns: int) -> None:
        for item in self._deframer.feed(data):
            if isinstance(item, Discarded):
                self.stats["discarded_bytes"] += len(item.wire) - 1
                self._tap(RawRecord("serial", t_host_ns, item.wire, ok=False))
                continue
            if not isinstance(item, Accepted):
                self.stats["rejected"] += 1
                self.stats[item.code.name] += 1
                self._tap(RawRecord("serial", t_host_ns, item.wire, ok=False))
                continue
            self._tap(RawRecord("serial", t_host_ns, item.wire))
            seq, frame = item.seq, item.frame
            if not isinstance(frame, Sample):
                self._reply(seq, frame, t_host_ns)
            elif self._check is not None:
                self._check.held.append((seq, frame, t_host_ns))
            else:
                self._deliver(seq, frame, t_host_ns)

    def _deliver(self, seq: int, frame: Sample, t_host_ns: int) -> None:
        sample = self._assembler.sample(seq, frame, t_host_ns)
        if sample is None:  # content the firmware cannot send: counted, kept raw only
            return
        self._samples.put(sample)

    def _reply(self, seq: int, frame: Frame, t_host_ns: int) -> None:
        check = self._check
        if check is not None and seq != 0:
            if isinstance(frame, Pong) and seq in check.ping_sent_ns:
                self._assembler.continues_run(frame.t_us, check.ping_sent_ns[seq], t_host_ns)
                self._end_check(verified=True)
                return
            if seq in check.ping_sent_ns:
                return  # the PING refused or garbled: the next one is due soon
        if isinstance(frame, Info):
            if self.info is not None and frame.device_id != self.info.device_id and not self._renaming:
                # Another dummy behind the same port name (replugged into another board): the
                # session goes on, but its calibration and meta.json would now be wrong.
                self.stats["device_changed"] += 1
            self.info = frame
            self._assembler.period_us = frame.period_us
            if seq == 0:  # the boot INFO: the device has just reset
                # Samples held since a reconnect came before it, from the run it ended.
                self._end_check(verified=True)
                self._assembler.booted(t_host_ns)
                return
            if check is not None and seq == check.info_seq:
                return  # the reconnect's own GET_INFO, answered into self.info
        if not self._replies.answer(seq, frame, t_host_ns):
            self.stats["device_errors" if isinstance(frame, Error) else "unmatched_replies"] += 1

    def _ping_for_check(self) -> None:
        check = self._check
        assert check is not None
        if len(check.ping_sent_ns) >= RECONNECT_PINGS:
            self._end_check(verified=False)
            return
        seq = self._replies.next_seq()
        check.next_ping_s = time.monotonic() + RECONNECT_PING_INTERVAL_S
        try:
            check.ping_sent_ns[seq] = self._send(Ping(seq), seq)
        except DummyarmError:
            self._disconnected()

    def _end_check(self, *, verified: bool) -> None:
        """End a reconnect check, the run judged (verified) or no answer come, and deliver the
        samples it held, in order."""
        check, self._check = self._check, None
        if check is None:
            return
        if not verified:
            self.stats["reconnects_unverified"] += 1
        for seq, frame, t_host_ns in check.held:
            self._deliver(seq, frame, t_host_ns)

    def _disconnected(self) -> None:
        self._end_check(verified=False)  # unplugged again before the PONG: keep what was held
        self.stats["disconnects"] += 1
        self.state = "disconnected"
        port, self._port = self._port, None
        if port is not None:
            port.close()
        self._deframer.reset()
        self._replies.fail_all()  # reply None: each request fails with a clear message

    def _try_reconnect(self) -> None:
        if self._stop.wait(self.reconnect_interval_s):
            return
        try:
            port = open_port(self.port, self.baudrate)
        except DummyarmError:
            self.stats["reconnect_attempts"] += 1
            return
        port.reset_input_buffer()  # what the device sent before the open is lost, and stale
        self._port = port
        self.stats["reconnects"] += 1
        self.state = "connected"
        # Ask again who is there (the handshake, answered asynchronously into self.info), then
        # whether its clock ran on while the port was closed.
        self._check = ReconnectCheck(info_seq=self._replies.next_seq())
        try:
            self._send(GetInfo(), self._check.info_seq)
        except DummyarmError:
            self._disconnected()
            return
        self._ping_for_check()

    # ---- commands ----

    def _send(self, frame: Frame, seq: int) -> int:
        port = self._port
        if port is None:
            raise DummyarmError(f"the dummy on {self.port} is disconnected (reconnecting)")
        t_ns = clock.now_ns()
        try:
            port.write(encode(frame, seq))
        except (serial.SerialException, OSError) as e:
            raise DummyarmError(f"could not write to {self.port}: {e}") from None
        return t_ns

    def request(
        self,
        frame: Frame,
        expect: type[F],
        timeout_s: float | None = None,
        on_reply: Callable[[Frame], None] | None = None,
    ) -> tuple[F, int, int]:
        """Send a command; return (answer, host send ns, host receive ns) or raise DummyarmError.

        `on_reply` runs in the reader thread as the answer arrives, before any later sample.
        """
        if self._closed:
            raise DummyarmError("the dummy link is closed")
        seq = self._replies.next_seq()
        pending = self._replies.expect(seq, on_reply)
        try:
            t_send_ns = self._send(frame, seq)
        except DummyarmError:
            self._replies.forget(seq)
            raise
        name = type_name(frame.TYPE)
        wait_s = self.reply_timeout_s if timeout_s is None else timeout_s
        if not pending.done.wait(wait_s):
            self._replies.forget(seq)
            self.stats["timeouts"] += 1
            raise DummyarmError(f"no answer from the dummy on {self.port} to {name} within {wait_s:g} s")
        return checked(pending.reply, expect, name, self.port), t_send_ns, pending.t_host_ns

    def start(self) -> None:
        self.request(Start(), Ack, on_reply=self._on_start_reply)

    def stop(self) -> None:
        self.request(Stop(), Ack, on_reply=self._on_stop_reply)

    # The device keeps sampling (and counting seq) while stopped. Samples it had queued before
    # the STOP may still arrive after its ACK, but none from before the START after the START's
    # ACK: that is where, in stream order, the seq jump of the pause is forgiven.
    def _on_stop_reply(self, frame: Frame) -> None:
        if isinstance(frame, Ack):
            self._paused = True

    def _on_start_reply(self, frame: Frame) -> None:
        if isinstance(frame, Ack) and self._paused:
            self._paused = False
            self._assembler.pause()

    def ping(self, token: int | None = None) -> PingResult:
        """One round trip: the host times it was sent and answered, and the device time between."""
        tok = (clock.now_ns() // 1000) & 0xFFFFFFFF if token is None else token
        pong, t_send, t_recv = self.request(Ping(tok), Pong)
        if pong.host_token != tok:
            raise DummyarmError(f"PONG carried token {pong.host_token}, sent {tok}")
        result = PingResult(t_send, self._assembler.unwrap_near(pong.t_us), t_recv)
        return result

    def close(self) -> None:
        if self._closed:
            return
        self._stop.set()
        super().close()
        if self._reader.is_alive() and self._reader is not threading.current_thread():
            self._reader.join(timeout=2.0)
        port, self._port = self._port, None
        if port is not None:
            port.close()
        self.state = "closed"
