"""The dummy's link: the stream of samples it delivers and the commands it takes (docs/protocol.md).

Sources are registered by name (`serial`, `file`; the twin adds its own) and imported only when
asked, as python-can does with its interfaces.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from dummyarm.timeline.streams import Stream, open_source


@dataclass(frozen=True, slots=True)
class DummySample:
    """One decoded SAMPLE frame from the dummy (docs/protocol.md)."""

    seq: int  # sample counter as sent, modulo 2**16
    t_device_us: int  # device clock at the sampling instant, unwrapped (monotonic, µs)
    adc: tuple[int, ...]  # six channels in joint order, `adc_bits` bits each
    adc_bits: int
    flags: int
    t_host_ns: int  # host monotonic clock when the frame's delimiter arrived


class DummyLink(Stream[DummySample]):
    """The dummy's link: samples in, commands out (docs/protocol.md)."""

    kind = "dummy"


# name -> (module, class); imported only when that source is opened.
DUMMY_SOURCES: dict[str, tuple[str, str]] = {
    "serial": ("dummyarm.dummy.links.serial", "SerialDummyLink"),
    "file": ("dummyarm.dummy.links.file", "FileDummyLink"),
}


def open_dummy(name: str, **kwargs: Any) -> DummyLink:
    """Open the dummy link `name` (e.g. "serial" with port=...)."""
    return open_source(DUMMY_SOURCES, "dummy", name, **kwargs)
