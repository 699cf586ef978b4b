"""The dummy's link: the stream of samples it delivers and the commands it takes (docs/protocol.md).

Sources are registered by name (`serial`; a test replays raw bytes with its own) and imported only when
asked, as python-can does with its interfaces.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from dummyarm.errors import DummyarmError
from dummyarm.stream import Stream, open_source

if TYPE_CHECKING:
    from dummyarm.dummy.protocol import Cal, Info


@dataclass(frozen=True, slots=True)
class DummySample:
    """One decoded SAMPLE frame from the dummy (docs/protocol.md)."""

    seq: int  # sample counter as sent, modulo 2**16
    t_device_us: int  # device clock at the sampling instant, unwrapped (monotonic, µs)
    adc: tuple[int, ...]  # six channels in joint order, `adc_bits` bits each
    adc_bits: int
    flags: int
    t_host_ns: int  # host monotonic clock when the frame's delimiter arrived


@dataclass(frozen=True, slots=True)
class PingResult:
    """One PING round trip: host send and receive times around the device's clock reading."""

    t_host_send_ns: int
    t_device_us: int  # unwrapped onto the same axis as DummySample.t_device_us
    t_host_recv_ns: int

    @property
    def round_trip_s(self) -> float:
        return (self.t_host_recv_ns - self.t_host_send_ns) * 1e-9


class DummyLink(Stream[DummySample]):
    """The dummy's link: samples in, commands out (docs/protocol.md).

    Every capability beyond delivering samples is declared here with a default, as python-can's
    BusABC declares what a bus can do: a source that has it overrides the default and sets its
    flag. Users ask the flag (`supports_ping`), never the object (`hasattr`).
    """

    kind = "dummy"
    supports_ping: ClassVar[bool] = False  # ping() answers (capture's timeline takes the round trips)
    supports_stored_calibration: ClassVar[bool] = False  # read_calibration() reads the EEPROM table
    info: Info | None = None  # the device's INFO (id, rate, firmware), once it has sent one
    # The most a sample's least delay from its instant to its receipt may be, which the session
    # timeline's bound carries until round trips measure it; None: a USB bridge's
    # (dummyarm.capture.session_timeline.DUMMY_LATENCY_FLOOR_S). A bench with a slower path says so.
    latency_floor_s: float | None = None

    def ping(self, token: int | None = None) -> PingResult:
        """One PING round trip (only where `supports_ping`)."""
        raise DummyarmError(f"{type(self).__name__} cannot ping the dummy")

    def read_calibration(self) -> Cal:
        """The calibration table stored on the device (only where `supports_stored_calibration`)."""
        raise DummyarmError(f"{type(self).__name__} cannot read the dummy's stored calibration")


# name -> (module, class); imported only when that source is opened.
DUMMY_SOURCES: dict[str, tuple[str, str]] = {
    "serial": ("dummyarm.dummy.links.serial", "SerialDummyLink"),
}


def open_dummy(name: str, **kwargs: Any) -> DummyLink:
    """Open the dummy link `name` (e.g. "serial" with port=...)."""
    return open_source(DUMMY_SOURCES, "dummy", name, **kwargs)
