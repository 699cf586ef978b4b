"""The `can` robot stream: TCP poses from a robot's CAN feedback frames (python-can + cantools).

Any python-can interface works, named `INTERFACE:CHANNEL` as on the command line (`slcan:/dev/
ttyACM0`, `socketcan:can0`, `pcan:PCAN_USBBUS1`, `virtual:bench`, `udp_multicast:239.74.163.2`).
A reader thread takes frames off the bus and stamps them on arrival; a bus that fails
mid-session (an adapter unplugged) is counted and reopened once a second without ending the
stream.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from pathlib import Path
from typing import Any

import can

from dummyarm.errors import DummyarmError
from dummyarm.robot.can.frames import CanPoseDecoder, pack_can_frame
from dummyarm.robot.stream import RobotSample, RobotStream
from dummyarm.stream import RawRecord

log = logging.getLogger(__name__)

PIPER_BITRATE = 1_000_000
# About 100 s of the PiPER's feedback (six frames at 200 Hz) while the consumer is held up.
DEFAULT_QUEUE_FRAMES = 120_000
# Interfaces whose channel is a real bus that needs a bit rate; the others ignore it.
_BITRATE_INTERFACES = {"slcan", "pcan", "kvaser", "ixxat", "vector", "gs_usb", "serial", "robotell"}


def parse_can_spec(spec: str) -> tuple[str, str]:
    """`INTERFACE:CHANNEL` → (interface, channel); only the first colon splits (IPv6 channels)."""
    interface, sep, channel = spec.partition(":")
    if not sep or not interface or not channel:
        raise DummyarmError(
            f"CAN bus {spec!r} is not INTERFACE:CHANNEL, "
            "e.g. slcan:/dev/ttyACM0, socketcan:can0, virtual:bench"
        )
    return interface, channel


def open_bus(interface: str, channel: str, bitrate: int | None = PIPER_BITRATE, **kwargs: Any) -> can.BusABC:
    """A python-can bus, with failures turned into a message a lab user can act on."""
    if interface not in can.VALID_INTERFACES:
        known = ", ".join(sorted(can.VALID_INTERFACES))
        raise DummyarmError(f"unknown CAN interface {interface!r}; python-can knows: {known}")
    if bitrate is not None and interface in _BITRATE_INTERFACES:
        kwargs["bitrate"] = bitrate
    try:
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except (can.CanError, OSError, ValueError, ImportError) as e:
        raise DummyarmError(f"cannot open CAN bus {interface}:{channel}: {e}") from None


class CanStream(RobotStream):
    """TCP poses decoded from CAN frames by a DBC profile (`piper` or `generic`)."""

    def __init__(
        self,
        interface: str,
        channel: str | None = None,
        profile: str = "piper",
        dbc: str | Path | None = None,
        bitrate: int | None = PIPER_BITRATE,
        euler_seq: str = "xyz",
        queue_frames: int = DEFAULT_QUEUE_FRAMES,
        max_set_span_s: float = 0.05,
        **bus_kwargs: Any,
    ) -> None:
        super().__init__()
        if channel is None:
            interface, channel = parse_can_spec(interface)
        self.decoder = CanPoseDecoder(profile, dbc, euler_seq, max_set_span_s)
        self.stats = self.decoder.stats  # one set of counters: frames, unknown ids, partial sets...
        self._bus_args = (interface, channel, bitrate, bus_kwargs)
        self._bus: can.BusABC | None = open_bus(interface, channel, bitrate, **bus_kwargs)
        self._retry_at_s = 0.0
        self.channel_info = f"{interface}:{channel}"
        self._queue: queue.Queue[tuple[can.Message, int]] = queue.Queue(queue_frames)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read_loop, name=f"can-{channel}", daemon=True)
        self._thread.start()

    # A thread takes frames off the bus as they come and stamps them with the host clock there,
    # so the receive time does not depend on when the consumer gets round to recv().
    def _read_loop(self) -> None:
        while not self._stop.is_set():
            if self._bus is None and not self._reopen():
                self._stop.wait(0.1)
                continue
            try:
                msg = self._bus.recv(0.1)
            except ValueError:  # a garbled line from a serial adapter (slcan): the bus is fine
                self.stats["garbled_lines"] += 1
                continue
            except (can.CanError, OSError) as e:
                if not self._stop.is_set():
                    self._bus_failed(e)
                continue
            if msg is None:
                continue
            try:
                self._queue.put_nowait((msg, time.monotonic_ns()))
            except queue.Full:
                self.stats["queue_overflow"] += 1
                if self.stats["queue_overflow"] == 1:
                    log.warning("CAN frames arrive faster than they are read; dropping (counted)")

    def _recv_internal(self, timeout: float | None) -> RobotSample | None:
        if self._closed:
            raise DummyarmError("the CAN stream was closed while waiting for a pose")
        try:
            # Bounded wait, so a reader blocked without a timeout notices close().
            msg, t_host_ns = self._queue.get(timeout=0.1 if timeout is None else timeout)
        except queue.Empty:
            return None
        raw = pack_can_frame(
            msg.arbitration_id, msg.data, msg.is_extended_id, msg.is_remote_frame, msg.is_error_frame
        )
        if msg.is_error_frame:
            self.stats["frames"] += 1
            self.stats["error_frames"] += 1
            self._tap(RawRecord("can", t_host_ns, raw, ok=False))
            return None
        sample = self.decoder.feed(
            msg.arbitration_id, msg.data, t_host_ns, msg.is_extended_id, msg.is_remote_frame
        )
        self._tap(RawRecord("can", t_host_ns, raw))
        return sample

    def _bus_failed(self, error: Exception) -> None:
        self.stats["bus_errors"] += 1
        if self.stats["bus_errors"] == 1:
            log.warning("CAN bus %s failed (%s); reopening every second", self.channel_info, error)
        bus, self._bus = self._bus, None
        if bus is not None:
            with contextlib.suppress(can.CanError, OSError, ValueError):
                bus.shutdown()
        self._retry_at_s = time.monotonic() + 1.0

    def _reopen(self) -> bool:
        if time.monotonic() < self._retry_at_s:
            return False
        interface, channel, bitrate, kwargs = self._bus_args
        try:
            self._bus = open_bus(interface, channel, bitrate, **kwargs)
        except DummyarmError:
            self._retry_at_s = time.monotonic() + 1.0
            return False
        self.stats["reconnects"] += 1
        log.info("CAN bus %s reopened", self.channel_info)
        return True

    def close(self) -> None:
        if self._closed:
            return
        super().close()
        self._stop.set()
        self._thread.join(timeout=1.0)
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None
