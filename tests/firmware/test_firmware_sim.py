"""The real firmware binary in simavr: timing, channels, oversampling, every command, bad input.

Two long batch runs start in the background when the module starts (60 s at 100 Hz with a
voltage schedule, 10 s at 1 kHz) and are checked at the end, while the command tests talk to a
third emulated board over a real pty with pyserial.
"""

from __future__ import annotations

import itertools
import math
import os
import struct
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from cobs import cobs
from dummyarm.dummy.protocol import (
    Ack,
    Cal,
    Error,
    ErrorCode,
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

from tests.support.simboard import (
    ELF,
    PERIOD_TICK_US,
    PTY_MV,
    BatchRun,
    Capture,
    PtyDevice,
    expected_counts,
    require_binaries,
    seq_gaps,
)

LONG_S = 61.0
SWITCH_S = 30.0
MV_FIRST = (250, 1250, 2250, 3250, 4250, 4900)
MV_SECOND = tuple(reversed(MV_FIRST))
FAST_S = 10.0


@pytest.fixture(scope="module", autouse=True)
def batch_runs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, BatchRun]]:
    require_binaries()
    tmp = tmp_path_factory.mktemp("batch")
    schedule = tmp / "schedule.txt"
    schedule.write_text(f"0 {' '.join(map(str, MV_FIRST))}\n{SWITCH_S} {' '.join(map(str, MV_SECOND))}\n")
    runs = {
        "long": BatchRun(["--schedule", str(schedule)], LONG_S, tmp / "long.bin"),
        "fast": BatchRun([], FAST_S, tmp / "fast.bin", commands=encode(SetRate(1000), 1)),
    }
    yield runs
    for run in runs.values():
        run.kill()


@pytest.fixture(scope="module")
def long_run(batch_runs: dict[str, BatchRun]) -> Capture:
    return batch_runs["long"].result()


@pytest.fixture(scope="module")
def fast_run(batch_runs: dict[str, BatchRun]) -> Capture:
    return batch_runs["fast"].result()


def adc10(sample: Sample) -> list[float]:
    return [a / 2 ** (sample.adc_bits - 10) for a in sample.adc]


def assert_counts(sample: Sample, mv: tuple[int, ...]) -> None:
    got = adc10(sample)
    want = [expected_counts(v) for v in mv]
    assert all(abs(g - w) <= 1 for g, w in zip(got, want, strict=True)), (got, want)


# ---- commands over the pty ------------------------------------------------------------------


def test_every_command_round_trips(device: PtyDevice) -> None:
    info = device.command(GetInfo())
    assert isinstance(info.frame, Info)
    assert (info.frame.protocol, info.frame.firmware_version) == (1, "1.0.0")
    assert info.frame.pins == (6, 4, 5, 0, 2, 1)
    assert (info.frame.rate_hz, info.frame.period_us, info.frame.oversampling) == (100, 10000, 1)
    assert (info.frame.baud, info.frame.streaming) == (500000, 1)

    device.collect(1)
    pong = device.command(Ping(0xDEADBEEF))
    assert isinstance(pong.frame, Pong) and pong.frame.host_token == 0xDEADBEEF
    # The device clock at the ping: between the samples streamed around the PONG.
    before, after = device.samples[-1].frame.t_us, device.collect(1)[0].frame.t_us
    assert before - 10_000 <= pong.frame.t_us <= after + 10_000

    assert device.command(SetDeviceId(23)).frame == Ack(SetDeviceId.TYPE)
    assert device.command(GetInfo()).frame.device_id == 23

    cal = device.command(ReadCal()).frame
    assert cal == Cal(0, 0, ((0.0, 0.0),) * 6)
    table = tuple((0.0045 * (j + 1), -1.5 + j) for j in range(6))
    assert device.command(WriteCal(1, table)).frame == Ack(WriteCal.TYPE)
    cal = device.command(ReadCal()).frame
    assert cal.valid == 1 and cal.format == 1
    assert all(
        math.isclose(g, wg, rel_tol=1e-6) and math.isclose(o, wo, rel_tol=1e-6)
        for (g, o), (wg, wo) in zip(cal.table, table, strict=True)
    )
    assert device.collect(3)[-1].frame.flags & SampleFlag.CAL_STORED

    stats = device.command(GetStats()).frame
    assert isinstance(stats, Stats) and stats.samples > 0 and stats.tx_dropped == 0
    assert device.command(ResetStats()).frame == Ack(ResetStats.TYPE)
    assert device.command(GetStats()).frame.samples < stats.samples

    # STOP pauses streaming while sampling (and seq) go on; START resumes.
    assert device.command(Stop()).frame == Ack(Stop.TYPE)
    before = device.samples[-1].seq
    n_at_stop = len(device.samples)
    stopped_at = device.command(Ping(1)).frame.t_us
    while device.command(Ping(2)).frame.t_us - stopped_at < 300_000:  # simulated time
        time.sleep(0.05)
    assert device.command(Start()).frame == Ack(Start.TYPE)
    during = device.samples[n_at_stop:]
    after = device.collect(1)[0].seq
    assert len(during) <= 1, during
    assert (after - before) & 0xFFFF >= 30  # sampling went on while nothing was sent
    assert not device.rejected


def test_rate_and_oversampling(device: PtyDevice) -> None:
    assert device.command(SetRate(200)).frame == Ack(SetRate.TYPE)
    samples = device.collect(40)[5:]
    periods = {b.frame.t_us - a.frame.t_us for a, b in itertools.pairwise(samples)}
    assert all(abs(p - 5000) <= PERIOD_TICK_US for p in periods), periods
    assert device.command(GetInfo()).frame.period_us == 5000

    # x16 needs 96 conversions of 52 us: refused at 200 Hz, accepted at 100 Hz.
    refused = device.command(SetOversampling(16)).frame
    assert refused == Error(SetOversampling.TYPE, ErrorCode.OUT_OF_RANGE)
    assert device.command(SetRate(100)).frame == Ack(SetRate.TYPE)
    for factor, bits in ((4, 11), (16, 12), (1, 10)):
        assert device.command(SetOversampling(factor)).frame == Ack(SetOversampling.TYPE)
        sample = device.collect(3)[-1].frame
        assert sample.adc_bits == bits
        assert_counts(sample, PTY_MV)
    # x16 fits 100 Hz: an Ack, not just any reply to the command (an Error carries the type too)
    assert device.command(SetOversampling(16)).frame == Ack(SetOversampling.TYPE)
    assert device.command(SetRate(1000)).frame == Error(SetRate.TYPE, ErrorCode.OUT_OF_RANGE)
    assert device.command(SetRate(9)).frame == Error(SetRate.TYPE, ErrorCode.OUT_OF_RANGE)
    assert device.command(SetOversampling(2)).frame == Error(SetOversampling.TYPE, ErrorCode.OUT_OF_RANGE)
    assert seq_gaps(device.samples) == []


def test_malformed_commands_get_errors_while_streaming_continues(device: PtyDevice) -> None:
    device.collect(5)
    good = encode(SetRate(100), 7)
    raw = bytearray(cobs.decode(good[:-1]))
    raw[-1] ^= 0x5A
    bad_crc = cobs.encode(bytes(raw)) + b"\x00"
    nan_cal = encode(WriteCal(1, ((float("nan"), 0.0),) + ((1.0, 0.0),) * 5), 8)

    def body(version: int, ftype: int, seq: int, payload: bytes = b"") -> bytes:
        b = struct.pack("<BBH", version, ftype, seq) + payload
        import binascii

        return cobs.encode(b + struct.pack("<H", binascii.crc_hqx(b, 0xFFFF))) + b"\x00"

    cases = [
        (bad_crc, Error(0, ErrorCode.BAD_CRC), 0),
        (body(1, 0x99, 11), Error(0x99, ErrorCode.UNKNOWN_TYPE), 11),
        (body(1, SetRate.TYPE, 12, b"\x05"), Error(SetRate.TYPE, ErrorCode.BAD_LENGTH), 12),
        (body(2, Start.TYPE, 0), Error(0, ErrorCode.BAD_VERSION), 0),
        (bytes([5, 1, 2, 0]), Error(0, ErrorCode.BAD_COBS), 0),
        (b"\x11" * 300 + b"\x00", Error(0, ErrorCode.TOO_LONG), 0),
        (cobs.encode(b"\x01\x81\x01") + b"\x00", Error(0, ErrorCode.BAD_LENGTH), 0),
        (nan_cal, Error(WriteCal.TYPE, ErrorCode.OUT_OF_RANGE), 8),
    ]
    for wire, want, seq in cases:
        device.send_raw(wire)
        assert device.wait_reply(seq).frame == want
    flagged = device.collect(3)
    assert any(s.frame.flags & SampleFlag.RX_ERROR for s in device.samples + flagged)
    stats = device.command(GetStats()).frame
    assert (stats.rx_bad_frames, stats.rx_overflows) == (7, 1)

    # A flood of noise cannot stall sampling: the sequence stays unbroken.
    noise = bytes((i * 73 + 19) % 256 for i in range(20_000))
    device.send_raw(noise + b"\x00")
    device.collect(200)
    assert device.command(GetInfo()).frame.rate_hz == 100
    assert seq_gaps(device.samples) == []
    assert all(not s.frame.flags & SampleFlag.TX_DROPPED for s in device.samples)


# ---- the long batch runs ---------------------------------------------------------------------


def test_boot_info_frame_first(long_run: Capture) -> None:
    first = long_run.frames[0]
    assert isinstance(first.frame, Info) and first.seq == 0
    assert first.frame.streaming == 1 and first.frame.rate_hz == 100


def test_period_exact_over_sixty_seconds_without_gaps(long_run: Capture) -> None:
    samples = long_run.samples
    assert not long_run.rejected
    assert len(samples) >= 6000
    assert samples[0].seq == 0
    assert seq_gaps(samples) == []
    t = [s.frame.t_us for s in samples]
    assert t[-1] - t[0] >= 60_000_000
    worst = max(abs((b - a) - 10_000) for a, b in itertools.pairwise(t))
    assert worst <= PERIOD_TICK_US, f"period off by {worst} us"
    assert all(s.frame.flags == 0 for s in samples)


def test_injected_voltages_come_back_in_joint_order(long_run: Capture) -> None:
    for s in long_run.samples:
        t_s = s.frame.t_us / 1e6
        if t_s < SWITCH_S - 0.001:
            assert_counts(s.frame, MV_FIRST)
        elif t_s > SWITCH_S + 0.011:
            assert_counts(s.frame, MV_SECOND)


def test_one_kilohertz_loses_nothing(fast_run: Capture) -> None:
    replies = fast_run.replies()
    assert [r.frame for r in replies[1:]] == [Ack(SetRate.TYPE)]
    after = [s for s in fast_run.samples if s.frame.t_us > 50_000]
    assert len(after) >= 9900
    assert not fast_run.rejected
    assert seq_gaps(fast_run.samples) == []
    t = [s.frame.t_us for s in after]
    assert max(abs((b - a) - 1000) for a, b in itertools.pairwise(t)) <= PERIOD_TICK_US
    assert all(s.frame.flags == 0 for s in after)


def test_drops_are_flagged_and_counted_when_the_line_is_too_slow(tmp_path: Path) -> None:
    # 1 kHz needs 104 % of 250000 baud: samples must be dropped, and every drop shown.
    slow = ELF.parent / "dummyarm-250000.elf"
    require_binaries()
    if not slow.exists():
        reason = f"{slow.name} missing: run `make firmware`"
        if os.environ.get("CI") == "true":
            pytest.fail(reason)
        pytest.skip(reason)
    run = BatchRun([], 1.5, tmp_path / "slow.bin", commands=encode(SetRate(1000), 1), elf=slow)
    cap = run.result()
    after = [s for s in cap.samples if s.frame.t_us > 50_000]
    lost = 0
    for a, b in itertools.pairwise(after):
        gap = (b.seq - a.seq) & 0xFFFF
        lost += gap - 1
        assert bool(b.frame.flags & SampleFlag.TX_DROPPED) == (gap > 1), (a, b)
        assert not b.frame.flags & SampleFlag.ADC_OVERRUN
    sent = len(after)
    assert 0.02 < lost / (lost + sent) < 0.2, (lost, sent)
