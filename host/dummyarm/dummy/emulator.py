"""The emulated dummy: the device side of docs/protocol.md, served on a pseudo-terminal.

`DummyDevice` is the firmware's behaviour on the wire with no I/O: sampling instants on its own
(optionally drifting) microsecond clock, seq counting every instant, flags, the UART transmit
buffer that drops whole samples when full, every command and every error answer, and the EEPROM
(device id, calibration table). `dummyarm.dummy.emulated_port.EmulatedDummy` serves it on a pty
whose slave path a host opens like /dev/ttyACM0.

Channel values come from `counts_at(t_s)` (six 10-bit counts, fractions allowed) or from joint
angles through `Potentiometers`, the inverse of a per-joint linear calibration.

A little over 300 lines: `DummyDevice` is the firmware's whole behaviour on the wire (sampling,
the TX buffer, every command and error, the EEPROM), one state machine best read in one place.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from dummyarm import params as hw
from dummyarm.dummy import firmware_constants as fw
from dummyarm.dummy.protocol import (
    COMMAND_TYPES,
    Accepted,
    Ack,
    Cal,
    Deframer,
    Error,
    ErrorCode,
    Frame,
    FrameError,
    GetInfo,
    GetStats,
    Info,
    Ping,
    Pong,
    ReadCal,
    ResetStats,
    Sample,
    SampleFlag,
    SetDeviceId,
    SetOversampling,
    SetRate,
    Start,
    Stats,
    Stop,
    WriteCal,
    encode,
)
from dummyarm.dummy.sampling import sampling_allowed
from dummyarm.errors import DummyarmError

# Timing and limits from the firmware's own definitions (dalink.h through the generated
# firmware_constants, explained in docs/firmware.md): Timer1 ticks at 250 kHz; six channels x
# oversampling conversions must fit in a period.
TICK_HZ = fw.DA_TICK_HZ
OVERSAMPLING_BITS = {1: fw.DA_ADC_BITS_X1, 4: fw.DA_ADC_BITS_X4, 16: fw.DA_ADC_BITS_X16}
CHANNELS = fw.DA_JOINTS
BAUD = fw.BOARD_BAUD
FIRMWARE_VERSION = (fw.DA_FW_MAJOR, fw.DA_FW_MINOR, fw.DA_FW_PATCH)
UNSET_DEVICE_ID = fw.DA_UNSET_DEVICE_ID
# The AVR's MCUSR reset-cause bits (PORF, WDRF), as the firmware reports them in INFO.
RESET_POWER_ON = 0x01
RESET_WATCHDOG = 0x08
EMPTY_TABLE = ((0.0, 0.0),) * CHANNELS


def period_us_for(rate_hz: int) -> int:
    """The exact timer period a rate gives: whole ticks, rounded half up as the firmware does."""
    return (TICK_HZ + rate_hz // 2) // rate_hz * (1_000_000 // TICK_HZ)


CountsAt = Callable[[float], Sequence[float]]


@dataclass(frozen=True)
class Potentiometers:
    """Joint angle -> ADC count per joint: the inverse of `angle = gain * counts10 + offset`."""

    gain_rad_per_count: tuple[float, ...]
    offset_rad: tuple[float, ...]

    @classmethod
    def nominal(cls, params: hw.HardwareParams | None = None) -> Potentiometers:
        """The original firmware's two-point constants (docs/sources.md) as the wiring of this dummy."""
        p = params or hw.load()
        return cls(
            tuple(j.nominal_gain_rad_per_count for j in p.joints),
            tuple(j.nominal_offset_rad for j in p.joints),
        )

    def counts(self, angles_rad: Sequence[float]) -> tuple[float, ...]:
        return tuple(
            (a - o) / g for a, g, o in zip(angles_rad, self.gain_rad_per_count, self.offset_rad, strict=True)
        )

    def counts_at(self, angles_at: Callable[[float], Sequence[float]]) -> CountsAt:
        return lambda t_s: self.counts(angles_at(t_s))


class DummyDevice:
    """The firmware's protocol behaviour, driven by true time `t_s` since power-up."""

    def __init__(
        self,
        counts_at: CountsAt,
        *,
        device_id: int = UNSET_DEVICE_ID,
        drift_ppm: float = 0.0,
        noise_counts: float = 0.0,
        seed: int = 0,
        tx_buffer_bytes: int = 1 << 16,
        pins: Sequence[int] | None = None,
        build_id: int = 0,
        bootloader_s: float = 0.0,
    ) -> None:
        self.counts_at = counts_at
        # The Mega's bootloader runs for about a second after every reset before the sketch
        # starts; 0 models a board that starts at once (the default, and the simulator's).
        self.bootloader_s = bootloader_s
        self.drift_ppm = drift_ppm
        self.noise_counts = noise_counts
        self.tx_buffer_bytes = tx_buffer_bytes
        self.build_id = build_id
        self.pins = tuple(pins) if pins is not None else tuple(j.adc_channel for j in hw.load().joints)
        self._rng = random.Random(seed)
        # Each outgoing frame's bytes pass through this when set: the line between device and
        # host, for injecting the faults a real cable shows (flipped bits, lost bytes).
        self.line_fault: Callable[[bytes], bytes] | None = None
        # EEPROM: survives resets.
        self.device_id = device_id
        self.cal_table: tuple[tuple[float, float], ...] | None = None
        self.tx = bytearray()
        self.power_on(RESET_POWER_ON)

    # ---- power and clock ----

    def power_on(self, reset_cause: int = RESET_POWER_ON, t_s: float = 0.0) -> None:
        """Reset at true time `t_s`: RAM state cleared, EEPROM kept; the boot INFO goes out
        when the sketch starts, `bootloader_s` later (micros() counts from there)."""
        self._t0_s = t_s + self.bootloader_s
        self._booted = False
        self.reset_cause = reset_cause
        self.rate_hz, self.oversampling, self.streaming = fw.DA_RATE_DEFAULT_HZ, 1, True
        self.period_us = period_us_for(self.rate_hz)
        self.seq = 0
        self.next_instant_us = self.period_us
        self.wdt_flag = bool(reset_cause & RESET_WATCHDOG)
        self.pending_flags = 0
        self._reset_stats()
        self.tx.clear()
        self._rx = Deframer()
        self._boot(t_s)

    def _boot(self, t_s: float) -> bool:
        """Whether the sketch runs at t_s; the first time it does, it sends the boot INFO."""
        if not self._booted and t_s >= self._t0_s:
            self._booted = True
            self._queue(self._info(), 0, droppable=False)
        return self._booted

    def _reset_stats(self) -> None:
        self.stats = dict(samples=0, tx_dropped=0, adc_overruns=0, rx_bad_frames=0, rx_overflows=0)

    def device_us(self, t_s: float) -> int:
        """The unwrapped micros() clock at true time t_s."""
        return int((t_s - self._t0_s) * (1.0 + self.drift_ppm * 1e-6) * 1e6)

    def true_s(self, device_us: int) -> float:
        return self._t0_s + device_us * 1e-6 / (1.0 + self.drift_ppm * 1e-6)

    def next_instant_s(self) -> float:
        return self.true_s(self.next_instant_us)

    # ---- sampling ----

    def advance(self, t_s: float) -> None:
        """Take every sample whose instant is at or before true time `t_s`."""
        if not self._boot(t_s):
            return
        now_us = self.device_us(t_s)
        while self.next_instant_us <= now_us:
            self._take_sample(self.next_instant_us)
            self.next_instant_us += self.period_us

    def _convert(self, value: float) -> int:
        reading = value + (self._rng.gauss(0.0, self.noise_counts) if self.noise_counts else 0.0)
        return min(1023, max(0, round(reading)))

    def _take_sample(self, instant_us: int) -> None:
        values = self.counts_at(self.true_s(instant_us))
        if len(values) != CHANNELS:
            raise DummyarmError(f"counts_at gave {len(values)} channels, the dummy has {CHANNELS}")
        shift = {1: 0, 4: 1, 16: 2}[self.oversampling]
        adc = tuple(sum(self._convert(v) for _ in range(self.oversampling)) >> shift for v in values)
        self.stats["samples"] += 1
        seq = self.seq
        self.seq = (self.seq + 1) & 0xFFFF
        if not self.streaming:
            return
        flags = self.pending_flags
        flags |= SampleFlag.WDT_RESET if self.wdt_flag else 0
        flags |= SampleFlag.CAL_STORED if self.cal_table is not None else 0
        sample = Sample(instant_us & 0xFFFFFFFF, adc, OVERSAMPLING_BITS[self.oversampling], int(flags))
        if self._queue(sample, seq, droppable=True):
            self.pending_flags = 0
        else:
            self.stats["tx_dropped"] += 1
            self.pending_flags |= SampleFlag.TX_DROPPED

    def _queue(self, frame: Frame, seq: int, *, droppable: bool) -> bool:
        wire = encode(frame, seq)
        if self.line_fault is not None:
            wire = self.line_fault(wire)
        if droppable and len(self.tx) + len(wire) > self.tx_buffer_bytes:
            return False
        self.tx += wire
        return True

    # ---- commands ----

    def receive(self, data: bytes, t_s: float) -> None:
        """Bytes from the host at true time t_s; answers go to `tx`."""
        self.advance(t_s)
        if not self._booted:
            return  # the bootloader has the line: what the host sends is lost
        for item in self._rx.feed(data):
            if isinstance(item, Accepted):
                self._command(item.frame, item.seq, t_s)
            else:
                self._bad_frame(item.error)

    def _bad_frame(self, error: FrameError) -> None:
        self.pending_flags |= SampleFlag.RX_ERROR
        command, code = error.command, error.code
        if command and command not in COMMAND_TYPES:
            code = ErrorCode.UNKNOWN_TYPE  # checked before the payload length, as the firmware does
        if code in (ErrorCode.UNKNOWN_TYPE, ErrorCode.BAD_LENGTH) and command:
            return self._refuse(command, error.seq, code)
        # Not read far enough to trust a type or seq: answered with command 0, seq 0.
        self.stats["rx_overflows" if code is ErrorCode.TOO_LONG else "rx_bad_frames"] += 1
        self._queue(Error(0, code), 0, droppable=False)
        return None

    def _refuse(self, ftype: int, seq: int, code: ErrorCode) -> None:
        self.stats["rx_bad_frames"] += 1
        self.pending_flags |= SampleFlag.RX_ERROR
        self._queue(Error(ftype, code), seq, droppable=False)

    def _command(self, frame: Frame, seq: int, t_s: float) -> None:
        ftype = frame.TYPE
        if ftype not in COMMAND_TYPES:
            return self._refuse(ftype, seq, ErrorCode.UNKNOWN_TYPE)
        reply: Frame = Ack(ftype)
        match frame:
            case Start():
                self.streaming = True
            case Stop():
                self.streaming = False
            case SetRate(rate_hz=rate):
                if not sampling_allowed(rate, self.oversampling):
                    return self._refuse(ftype, seq, ErrorCode.OUT_OF_RANGE)
                self._set_period(rate)
            case SetOversampling(factor=factor):
                if not sampling_allowed(self.rate_hz, factor):
                    return self._refuse(ftype, seq, ErrorCode.OUT_OF_RANGE)
                self.oversampling = factor
            case GetInfo():
                reply = self._info()
            case Ping(host_token=token):
                reply = Pong(token, self.device_us(t_s) & 0xFFFFFFFF)
            case ReadCal():
                table = self.cal_table
                reply = Cal(1, 1, table) if table is not None else Cal(0, 0, EMPTY_TABLE)
            case WriteCal():
                if not frame.is_storable():
                    return self._refuse(ftype, seq, ErrorCode.OUT_OF_RANGE)
                self.cal_table = frame.table  # already float32 values, as the EEPROM keeps them
            case ResetStats():
                self._reset_stats()
                self.wdt_flag = False
            case GetStats():
                reply = Stats(**self.stats)
            case SetDeviceId(device_id=device_id):
                self.device_id = device_id
        self._queue(reply, seq, droppable=False)
        return None

    def _set_period(self, rate_hz: int) -> None:
        last_instant = self.next_instant_us - self.period_us
        self.rate_hz = rate_hz
        self.period_us = period_us_for(rate_hz)
        self.next_instant_us = last_instant + self.period_us

    def _info(self) -> Info:
        major, minor, patch = FIRMWARE_VERSION
        return Info(
            1, major, minor, patch, self.build_id, self.device_id, self.rate_hz, self.period_us,
            self.oversampling, int(self.streaming), BAUD, self.pins, self.reset_cause,
        )  # fmt: skip


def still(counts: Sequence[float]) -> CountsAt:
    """A dummy held still: constant channel values."""
    values = tuple(counts)
    return lambda t_s: values


def sine_sweep(centre: Sequence[float], amplitude: float, period_s: float) -> CountsAt:
    """Each channel swinging about its centre, phase-shifted per joint (a moving dummy)."""
    c = tuple(centre)
    return lambda t_s: tuple(
        v + amplitude * math.sin(2 * math.pi * (t_s / period_s + i / 6)) for i, v in enumerate(c)
    )
