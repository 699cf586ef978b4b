"""The serial link against the real firmware, running in simavr behind a pty (build/sim)."""

from __future__ import annotations

import binascii
import itertools
import math
import os
import struct
import subprocess
import time

import pytest
import serial
from cobs import cobs
from dummyarm.dummy import protocol as p
from dummyarm.dummy.emulated_port import EmulatedDummy
from dummyarm.dummy.emulator import DummyDevice
from dummyarm.dummy.links.serial import SerialDummyLink
from dummyarm.dummy.simavr import launch_harness, missing_binaries
from dummyarm.errors import DummyarmError

from tests.support.link_helpers import drain, load_vectors, take, wait_for
from tests.support.waits import EVENT_WAIT_S

MV = (2170, 405, 859, 2622, 879, 1637)  # joint order

if missing_binaries():
    missing = " or ".join(str(p) for p in missing_binaries())
    if os.environ.get("CI") == "true":
        pytest.fail(f"{missing} is missing under CI: run `make firmware sim`", pytrace=False)
    pytest.skip(f"{missing} not built (make firmware sim)", allow_module_level=True)


@pytest.fixture(scope="module")
def firmware_port(tmp_path_factory):
    pty_file = tmp_path_factory.mktemp("sim") / "pty"
    mv = ",".join(str(v) for v in MV)
    proc = launch_harness(
        "--uart",
        "pty",
        "--pty-file",
        str(pty_file),
        "--mv",
        mv,
        "--realtime",
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        wait_for(lambda: pty_file.exists() and pty_file.read_text().strip(), what="the simulator's pty")
        yield pty_file.read_text().strip()
    finally:
        proc.terminate()
        proc.wait(timeout=5)


@pytest.fixture(scope="module")
def link(firmware_port):
    with SerialDummyLink(firmware_port, reply_timeout_s=EVENT_WAIT_S) as link:
        yield link


def test_handshake_reports_the_firmware(link):
    info = link.info
    assert info.protocol == 1 and info.firmware_version == "1.0.0"
    assert (info.rate_hz, info.period_us, info.baud) == (100, 10_000, 500_000)
    assert info.pins == (6, 4, 5, 0, 2, 1)


def test_samples_are_the_injected_voltages_in_joint_order_without_gaps(link):
    drain(link)
    got = take(link, 50)
    for s in got:
        for count, mv in zip(s.adc, MV, strict=True):
            assert abs(count - mv * 1023 / 5000) <= 1.5
    assert {b.t_device_us - a.t_device_us for a, b in itertools.pairwise(got)} <= {9996, 10000, 10004}
    assert link.stats["lost_samples"] == 0 and link.stats["rejected"] == 0


def test_commands_round_trip(link):
    link.set_rate(500)
    assert link.info.period_us == 2000
    drain(link)
    got = take(link, 20)
    assert all(abs(b.t_device_us - a.t_device_us - 2000) <= 4 for a, b in itertools.pairwise(got))
    with pytest.raises(DummyarmError, match="OUT_OF_RANGE"):
        link.set_oversampling(16)
    link.set_rate(100)
    link.set_oversampling(4)
    drain(link)
    assert take(link, 2)[-1].adc_bits == 11
    link.set_oversampling(1)
    r = link.ping()
    assert r.t_host_send_ns < r.t_host_recv_ns
    table = tuple((0.0044 + i * 1e-5, -1.5 + i / 10) for i in range(6))
    link.write_calibration(table)
    cal = link.read_calibration()
    assert cal.valid == 1
    assert all(
        math.isclose(a, b, rel_tol=1e-6)
        for pa, pb in zip(table, cal.table, strict=True)
        for a, b in zip(pa, pb, strict=True)
    )
    link.set_device_id(4242)
    assert link.get_info().device_id == 4242
    assert link.get_stats().samples > 0
    link.stop()
    # A PONG follows, on the line, every sample queued before the STOP: after one round trip the
    # stragglers are in; after a second, a stopped device has sent nothing more.
    link.ping()
    drain(link)
    link.ping()
    assert drain(link) == []
    link.start()
    take(link, 3)
    assert link.stats["lost_samples"] == 0


# ---- the emulated dummy answers byte for byte as the firmware does ----


def exchange(port: serial.Serial, wire: bytes, samples: int = 2) -> tuple[list[p.Accepted], int | None]:
    """Send one frame; return the answers and the flags of the `samples` samples after them, OR-ed.

    Two samples: one taken just before the command was handled may still be sent after the
    answer, and carry the state from before it. A stopped device sends none (samples=0). The wait
    ends on what arrives, not on a clock: EVENT_WAIT_S is only the ceiling of a device that hangs.
    """
    port.write(wire)
    d, answers, flags = p.Deframer(), [], []
    deadline = time.monotonic() + EVENT_WAIT_S
    while time.monotonic() < deadline and not (answers and len(flags) >= samples):
        for item in d.feed(port.read(port.in_waiting or 1)):
            if not isinstance(item, p.Accepted):
                continue
            if not isinstance(item.frame, p.Sample):
                answers.append(item)
            elif answers:
                flags.append(item.frame.flags)
    return answers, (flags[0] | flags[1]) if len(flags) >= 2 else None


def synced_info(port: serial.Serial, seq: int) -> p.Accepted:
    """GET_INFO's answer, after everything the device sent before it (its boot INFO, whenever a
    loaded host's simulator gets to send it) has been read and dropped."""
    port.write(p.encode(p.GetInfo(), seq))
    d = p.Deframer()
    deadline = time.monotonic() + EVENT_WAIT_S
    while time.monotonic() < deadline:
        for item in d.feed(port.read(port.in_waiting or 1)):
            if isinstance(item, p.Accepted) and isinstance(item.frame, p.Info) and item.seq == seq:
                port.reset_input_buffer()  # samples after it: the script's exchanges start clean
                return item
    raise AssertionError(f"no answer to GET_INFO (seq {seq}) in {EVENT_WAIT_S} s")


def short_ping() -> bytes:
    body = struct.pack("<BBH", 1, 0x86, 12) + b"\x01"
    return cobs.encode(body + struct.pack("<H", binascii.crc_hqx(body, 0xFFFF))) + b"\x00"


def test_emulated_dummy_answers_as_the_firmware(tmp_path):
    vectors = {name: wire for name, wire, _ in load_vectors()}
    script = [
        vectors[n]
        for n in (
            "bad_crc", "bad_cobs", "too_long", "bad_version", "bad_length_header", "cmd_set_rate",
            "cmd_set_oversampling", "cmd_read_cal", "cmd_write_cal", "cmd_read_cal", "cmd_set_device_id",
            "cmd_get_info", "cmd_stop", "cmd_start",
        )
    ] + [p.encode(p.SetRate(100), 20), p.encode(p.Sample(0, (0,) * 6, 10, 0), 21), short_ping(),
         p.encode(p.SetOversampling(3), 22), vectors["cmd_ping"], vectors["cmd_get_info"]]  # fmt: skip
    pty_file = tmp_path / "pty"
    proc = launch_harness(
        "--uart",
        "pty",
        "--pty-file",
        str(pty_file),
        "--realtime",
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_for(lambda: pty_file.exists() and pty_file.read_text().strip(), what="the simulator's pty")
        with serial.Serial(pty_file.read_text().strip(), 500_000, timeout=0.05, exclusive=True) as fw:
            info = synced_info(fw, 30)
            device = DummyDevice(lambda t_s: (500,) * 6, build_id=info.frame.build_id)
            with (
                EmulatedDummy(device) as emu,
                serial.Serial(emu.port, 500_000, timeout=0.05, exclusive=True) as em,
            ):
                synced_info(em, 30)
                for wire in script:
                    samples = 0 if wire == vectors["cmd_stop"] else 2
                    want, want_flags = exchange(fw, wire, samples)
                    got, got_flags = exchange(em, wire, samples)
                    assert want, wire.hex()
                    for w, g in zip(want, got, strict=True):
                        if isinstance(w.frame, p.Pong):  # the clock reading differs, nothing else
                            assert (g.seq, g.frame.host_token) == (w.seq, w.frame.host_token)
                        else:
                            assert g.wire == w.wire, (wire.hex(), w, g)
                    if wire != vectors["cmd_stop"]:  # a sample already in flight may follow STOP's ACK
                        assert got_flags == want_flags, wire.hex()
                (w,), _ = exchange(fw, p.encode(p.GetStats(), 40))
                (g,), _ = exchange(em, p.encode(p.GetStats(), 40))
                assert (g.frame.rx_bad_frames, g.frame.rx_overflows) == (
                    w.frame.rx_bad_frames,
                    w.frame.rx_overflows,
                )
    finally:
        proc.terminate()
        proc.wait(timeout=5)
