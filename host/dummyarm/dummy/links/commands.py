"""The dummy's plain commands (docs/protocol.md), on top of one request/reply exchange.

`DummyCommands` is mixed into a link that implements `request()`; the commands whose answers
the link itself must act on in stream order (START, STOP, PING) stay with the link.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable
from typing import TypeVar

from dummyarm.dummy.protocol import (
    Ack,
    Cal,
    Frame,
    GetInfo,
    GetStats,
    Info,
    ReadCal,
    ResetStats,
    SetDeviceId,
    SetOversampling,
    SetRate,
    Stats,
    WriteCal,
)
from dummyarm.dummy.sampling import check_rate_hz
from dummyarm.errors import DummyarmError

F = TypeVar("F", bound=Frame)


class DummyCommands:
    """SET_RATE, SET_OVERSAMPLING, GET_INFO, READ/WRITE_CAL, GET/RESET_STATS, SET_DEVICE_ID."""

    _renaming = False  # SET_DEVICE_ID in flight: the link then expects a new id in INFO
    info: Info | None  # the device's INFO once it sent one (declared by DummyLink)

    @abstractmethod
    def request(
        self,
        frame: Frame,
        expect: type[F],
        timeout_s: float | None = None,
        on_reply: Callable[[Frame], None] | None = None,
    ) -> tuple[F, int, int]:
        """Send a command; return (answer, host send ns, host receive ns) or raise DummyarmError."""

    def _ack(self, frame: Frame) -> None:
        self.request(frame, Ack)

    def set_rate(self, rate_hz: int) -> None:
        """Sample at `rate_hz`, checked first against the firmware's limits at its oversampling."""
        check_rate_hz(int(rate_hz), self.info.oversampling if self.info is not None else 1)
        self._ack(SetRate(int(rate_hz)))
        self.get_info()

    def set_oversampling(self, factor: int) -> None:
        self._ack(SetOversampling(int(factor)))
        self.get_info()

    def get_info(self) -> Info:
        info, _, _ = self.request(GetInfo(), Info)
        return info

    def read_calibration(self) -> Cal:
        cal, _, _ = self.request(ReadCal(), Cal)
        return cal

    def write_calibration(self, table: tuple[tuple[float, float], ...]) -> None:
        self._ack(WriteCal(1, tuple((float(g), float(o)) for g, o in table)))

    def get_stats(self) -> Stats:
        stats, _, _ = self.request(GetStats(), Stats)
        return stats

    def reset_stats(self) -> None:
        self._ack(ResetStats())

    def set_device_id(self, device_id: int) -> None:
        if not 0 <= device_id < 0xFFFFFFFF:
            raise DummyarmError(f"device id must be 0..{0xFFFFFFFE}, not {device_id}")
        self._renaming = True
        try:
            self._ack(SetDeviceId(device_id))
            self.get_info()
        finally:
            self._renaming = False
