"""Frames of the dummy's serial protocol v1 (docs/protocol.md): typed values, encode, decode.

A frame on the wire is COBS(body || crc16_le) 0x00 with body = version | type | seq | payload.
`encode(frame, seq)` gives those wire bytes; `decode_body(raw)` takes the COBS-decoded bytes
(body and CRC) and returns a `Decoded`, or raises `FrameError` naming the protocol's error code.

About 400 lines: one small dataclass per frame type of docs/protocol.md, a catalogue that is
checked against the spec best when read whole.
"""

from __future__ import annotations

import binascii
import math
import struct
from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar

from cobs import cobs

from dummyarm.errors import DummyarmError

VERSION = 1
MAX_BODY = 64  # DA_MAX_BODY: version, type, seq and payload
HEADER_LEN = 4
CRC_LEN = 2
# COBS adds one byte per 254 for inputs this short, so no valid frame is longer than this.
MAX_ENCODED = MAX_BODY + CRC_LEN + 1

_HEADER = struct.Struct("<BBH")
_CRC = struct.Struct("<H")


class ErrorCode(IntEnum):
    """Error codes of ERROR frames (docs/protocol.md, Errors)."""

    BAD_CRC = 1
    BAD_LENGTH = 2
    UNKNOWN_TYPE = 3
    OUT_OF_RANGE = 4
    BAD_VERSION = 5
    TOO_LONG = 6
    BAD_COBS = 7


class SampleFlag(IntEnum):
    ADC_OVERRUN = 0x01
    TX_DROPPED = 0x02
    WDT_RESET = 0x04
    CAL_STORED = 0x08
    RX_ERROR = 0x10


class FrameError(DummyarmError):
    """A frame a receiver rejects; `code` is the protocol's error code for it.

    `command` and `seq` are the frame's type and seq when the header could be trusted (the CRC
    matched), else 0, as an ERROR frame answering it reports them.
    """

    def __init__(self, code: ErrorCode, detail: str, command: int = 0, seq: int = 0) -> None:
        super().__init__(f"{code.name}: {detail}")
        self.code = code
        self.command = command
        self.seq = seq


# ---- frame types -------------------------------------------------------------------------------


class Frame:
    """Base of all frame payload types; `TYPE` is the wire type byte.

    Plain (not frozen) slotted dataclasses: a frozen one costs three times as much to build,
    and the capture path builds one per sample.
    """

    __slots__ = ()
    TYPE: ClassVar[int]
    _layout: ClassVar[struct.Struct]

    def payload(self) -> bytes:
        return self._layout.pack(*self._fields())

    def _fields(self) -> tuple:
        return tuple(getattr(self, name) for name in self.__slots__)  # type: ignore[attr-defined]

    @classmethod
    def from_payload(cls, payload: bytes) -> Frame:
        return cls(*cls._layout.unpack_from(payload))


@dataclass(slots=True)
class Sample(Frame):
    TYPE: ClassVar[int] = 0x01
    _layout: ClassVar[struct.Struct] = struct.Struct("<I6HBB")
    t_us: int
    adc: tuple[int, ...]  # joint0..5, adc_bits bits each
    adc_bits: int
    flags: int

    def payload(self) -> bytes:
        return self._layout.pack(self.t_us, *self.adc, self.adc_bits, self.flags)

    @classmethod
    def from_payload(cls, payload: bytes) -> Sample:
        v = cls._layout.unpack_from(payload)
        return cls(v[0], v[1:7], v[7], v[8])


@dataclass(slots=True)
class Info(Frame):
    TYPE: ClassVar[int] = 0x02
    _layout: ClassVar[struct.Struct] = struct.Struct("<BBBBIIHIBBI6BB")
    protocol: int
    fw_major: int
    fw_minor: int
    fw_patch: int
    build_id: int
    device_id: int
    rate_hz: int
    period_us: int
    oversampling: int
    streaming: int
    baud: int
    pins: tuple[int, ...]
    reset_cause: int

    @property
    def firmware_version(self) -> str:
        return f"{self.fw_major}.{self.fw_minor}.{self.fw_patch}"

    def payload(self) -> bytes:
        f = self._fields()
        return self._layout.pack(*f[:11], *self.pins, self.reset_cause)

    @classmethod
    def from_payload(cls, payload: bytes) -> Info:
        v = cls._layout.unpack_from(payload)
        return cls(*v[:11], v[11:17], v[17])


@dataclass(slots=True)
class Pong(Frame):
    TYPE: ClassVar[int] = 0x03
    _layout: ClassVar[struct.Struct] = struct.Struct("<II")
    host_token: int
    t_us: int


@dataclass(slots=True)
class Ack(Frame):
    TYPE: ClassVar[int] = 0x04
    _layout: ClassVar[struct.Struct] = struct.Struct("<B")
    command: int


@dataclass(slots=True)
class Error(Frame):
    TYPE: ClassVar[int] = 0x05
    _layout: ClassVar[struct.Struct] = struct.Struct("<BB")
    command: int
    code: int


_TABLE = struct.Struct("<12f")


def _pack_table(table: tuple[tuple[float, float], ...]) -> bytes:
    if len(table) != 6:
        raise DummyarmError(f"a calibration table has 6 joints, not {len(table)}")
    return _TABLE.pack(*(x for pair in table for x in pair))


def _unpack_table(data: bytes, offset: int) -> tuple[tuple[float, float], ...]:
    v = _TABLE.unpack_from(data, offset)
    return tuple((v[2 * i], v[2 * i + 1]) for i in range(6))


@dataclass(slots=True)
class Cal(Frame):
    """The EEPROM's calibration table: per joint (gain rad/count10, offset rad)."""

    TYPE: ClassVar[int] = 0x06
    _layout: ClassVar[struct.Struct] = struct.Struct("<BB48s")
    valid: int
    format: int
    table: tuple[tuple[float, float], ...]

    def payload(self) -> bytes:
        return bytes([self.valid, self.format]) + _pack_table(self.table)

    @classmethod
    def from_payload(cls, payload: bytes) -> Cal:
        cls._layout.unpack_from(payload)  # length check
        return cls(payload[0], payload[1], _unpack_table(payload, 2))


@dataclass(slots=True)
class Stats(Frame):
    TYPE: ClassVar[int] = 0x07
    _layout: ClassVar[struct.Struct] = struct.Struct("<5I")
    samples: int
    tx_dropped: int
    adc_overruns: int
    rx_bad_frames: int
    rx_overflows: int


@dataclass(slots=True)
class _Empty(Frame):
    _layout: ClassVar[struct.Struct] = struct.Struct("")

    def payload(self) -> bytes:
        return b""

    @classmethod
    def from_payload(cls, payload: bytes) -> Frame:
        return cls()


@dataclass(slots=True)
class Start(_Empty):
    TYPE: ClassVar[int] = 0x81


@dataclass(slots=True)
class Stop(_Empty):
    TYPE: ClassVar[int] = 0x82


@dataclass(slots=True)
class SetRate(Frame):
    TYPE: ClassVar[int] = 0x83
    _layout: ClassVar[struct.Struct] = struct.Struct("<H")
    rate_hz: int


@dataclass(slots=True)
class SetOversampling(Frame):
    TYPE: ClassVar[int] = 0x84
    _layout: ClassVar[struct.Struct] = struct.Struct("<B")
    factor: int


@dataclass(slots=True)
class GetInfo(_Empty):
    TYPE: ClassVar[int] = 0x85


@dataclass(slots=True)
class Ping(Frame):
    TYPE: ClassVar[int] = 0x86
    _layout: ClassVar[struct.Struct] = struct.Struct("<I")
    host_token: int


@dataclass(slots=True)
class ReadCal(_Empty):
    TYPE: ClassVar[int] = 0x87


@dataclass(slots=True)
class WriteCal(Frame):
    TYPE: ClassVar[int] = 0x88
    _layout: ClassVar[struct.Struct] = struct.Struct("<B48s")
    format: int
    table: tuple[tuple[float, float], ...]

    def payload(self) -> bytes:
        return bytes([self.format]) + _pack_table(self.table)

    @classmethod
    def from_payload(cls, payload: bytes) -> WriteCal:
        cls._layout.unpack_from(payload)
        return cls(payload[0], _unpack_table(payload, 1))

    def is_storable(self) -> bool:
        """What the device checks before storing: format 1 and finite numbers only."""
        return self.format == 1 and all(math.isfinite(x) for pair in self.table for x in pair)


@dataclass(slots=True)
class ResetStats(_Empty):
    TYPE: ClassVar[int] = 0x89


@dataclass(slots=True)
class GetStats(_Empty):
    TYPE: ClassVar[int] = 0x8A


@dataclass(slots=True)
class SetDeviceId(Frame):
    TYPE: ClassVar[int] = 0x8B
    _layout: ClassVar[struct.Struct] = struct.Struct("<I")
    device_id: int


FRAME_TYPES: dict[int, type[Frame]] = {
    cls.TYPE: cls
    for cls in (
        Sample, Info, Pong, Ack, Error, Cal, Stats,
        Start, Stop, SetRate, SetOversampling, GetInfo, Ping, ReadCal, WriteCal, ResetStats, GetStats,
        SetDeviceId,
    )
}  # fmt: skip
COMMAND_TYPES = frozenset(t for t in FRAME_TYPES if t & 0x80)
_MIN_PAYLOAD = {t: cls._layout.size for t, cls in FRAME_TYPES.items()}


def type_name(ftype: int) -> str:
    cls = FRAME_TYPES.get(ftype)
    return _NAMES[cls] if cls else f"0x{ftype:02X}"


def _snake_upper(name: str) -> str:
    out = "".join("_" + c if c.isupper() and i else c for i, c in enumerate(name))
    return out.upper()


_NAMES = {cls: _snake_upper(cls.__name__) for cls in FRAME_TYPES.values()}


@dataclass(slots=True)
class Decoded:
    """A frame that passed every check, with the seq it carried."""

    seq: int
    frame: Frame

    @property
    def type_name(self) -> str:
        return _NAMES[type(self.frame)]


def encode_body(frame: Frame, seq: int, version: int = VERSION) -> bytes:
    return _HEADER.pack(version, frame.TYPE, seq & 0xFFFF) + frame.payload()


def encode(frame: Frame, seq: int) -> bytes:
    """The frame as sent on the wire: COBS(body || crc16_le) followed by the 0x00 delimiter."""
    body = encode_body(frame, seq)
    if len(body) > MAX_BODY:
        raise DummyarmError(f"{type_name(frame.TYPE)} body of {len(body)} bytes exceeds {MAX_BODY}")
    return cobs.encode(body + _CRC.pack(binascii.crc_hqx(body, 0xFFFF))) + b"\x00"


def decode_body(raw: bytes) -> Decoded:
    """Check and decode COBS-decoded bytes (body || crc16_le); raise FrameError when rejected."""
    return Decoded(*parse_body(raw))


_SAMPLE_RAW = struct.Struct("<BBHI6HBBH")  # a whole SAMPLE body with its CRC


def parse_body(raw: bytes) -> tuple[int, Frame]:
    """decode_body without the wrapper: (seq, frame). The deframer's hot path."""
    n = len(raw)
    if n == _SAMPLE_RAW.size and raw[1] == Sample.TYPE and raw[0] == VERSION:
        # Nearly every frame is a sample: one unpack instead of slicing body and payload.
        v = _SAMPLE_RAW.unpack(raw)
        if binascii.crc_hqx(raw[:-CRC_LEN], 0xFFFF) == v[12]:
            return v[2], Sample(v[3], v[4:10], v[10], v[11])
    if n < HEADER_LEN + CRC_LEN:
        raise FrameError(ErrorCode.BAD_LENGTH, f"{n} bytes is shorter than a header and CRC")
    if n > MAX_BODY + CRC_LEN:
        raise FrameError(ErrorCode.TOO_LONG, f"{n - CRC_LEN} byte body exceeds {MAX_BODY}")
    body = raw[:-CRC_LEN]
    if binascii.crc_hqx(body, 0xFFFF) != raw[-2] | raw[-1] << 8:
        raise FrameError(ErrorCode.BAD_CRC, "CRC mismatch")
    version, ftype, seq = _HEADER.unpack_from(body)
    if version != VERSION:
        raise FrameError(ErrorCode.BAD_VERSION, f"protocol version {version}, expected {VERSION}", ftype, seq)
    cls = FRAME_TYPES.get(ftype)
    if cls is None:
        raise FrameError(ErrorCode.UNKNOWN_TYPE, f"unknown frame type 0x{ftype:02X}", ftype, seq)
    payload = body[HEADER_LEN:]
    if len(payload) < _MIN_PAYLOAD[ftype]:
        raise FrameError(
            ErrorCode.BAD_LENGTH,
            f"{_NAMES[cls]} payload of {len(payload)} bytes, needs {_MIN_PAYLOAD[ftype]}",
            ftype,
            seq,
        )
    return seq, cls.from_payload(payload)


def decode_wire(encoded: bytes) -> Decoded:
    """Decode one frame's COBS bytes (without the delimiter)."""
    if len(encoded) > MAX_ENCODED:
        raise FrameError(ErrorCode.TOO_LONG, f"{len(encoded)} bytes before the delimiter")
    try:
        raw = cobs.decode(encoded)
    except cobs.DecodeError as e:
        raise FrameError(ErrorCode.BAD_COBS, str(e)) from None
    return decode_body(raw)
