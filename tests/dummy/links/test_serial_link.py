"""The serial dummy link against the emulated dummy, over a real pseudo-terminal."""

from __future__ import annotations

import itertools
import math
import os
import time

import pytest
from dummyarm.dummy import protocol as p
from dummyarm.dummy.emulated_port import EmulatedDummy
from dummyarm.dummy.emulator import DummyDevice, still
from dummyarm.dummy.link import open_dummy
from dummyarm.dummy.links.serial import SerialDummyLink
from dummyarm.errors import DummyarmError

from tests.support.file_dummy_link import FileDummyLink
from tests.support.link_helpers import COUNTS, drain, take, wait_for


@pytest.fixture
def emu(tmp_path):
    with EmulatedDummy(DummyDevice(still(COUNTS), device_id=23), link=tmp_path / "ttyDUMMY") as e:
        yield e


@pytest.fixture
def link(emu):
    with open_dummy("serial", port=emu.port) as link:
        yield link


def test_handshake_and_exact_sample_bytes(emu):
    raw = []
    link = SerialDummyLink(emu.port)
    link.raw_tap = raw.append
    drain(link)  # samples that arrived before the tap was set
    try:
        assert link.info.device_id == 23 and link.info.firmware_version == "1.0.0"
        assert (link.info.rate_hz, link.info.period_us, link.info.baud) == (100, 10_000, 500_000)
        got = take(link, 10)
    finally:
        link.close()
    seqs = [s.seq for s in got]
    assert seqs == list(range(seqs[0], seqs[0] + 10))
    for s in got:
        assert s.adc == COUNTS and s.adc_bits == 10 and s.flags == 0
        assert s.t_device_us == (s.seq + 1) * 10_000  # first instant one period after power-up
    samples_raw = [r for r in raw if r.data[2] == 0x01 or p.decode_wire(r.data[:-1]).type_name == "SAMPLE"]
    by_seq = {p.decode_wire(r.data[:-1]).seq: r for r in samples_raw}
    for s in got:
        want = p.encode(p.Sample(s.t_device_us, COUNTS, 10, 0), s.seq)
        assert by_seq[s.seq].data == want and by_seq[s.seq].ok
        assert by_seq[s.seq].t_host_ns == s.t_host_ns
    assert link.stats["lost_samples"] == 0 and link.stats["rejected"] == 0
    assert link.stats["device_resets"] == 0  # a boot INFO before the first sample starts the run


def test_rate_oversampling_stop_start(emu, link):
    link.set_rate(1000)
    assert link.info.rate_hz == 1000 and link.info.period_us == 1000
    drain(link)
    got = take(link, 50)
    assert {b.t_device_us - a.t_device_us for a, b in itertools.pairwise(got)} == {1000}
    with pytest.raises(DummyarmError, match="OUT_OF_RANGE"):
        link.set_oversampling(16)  # 6 x 16 conversions do not fit in 1 ms
    with pytest.raises(DummyarmError, match=r"10\.\.1000 Hz; 5 Hz is out of range"):
        link.set_rate(5)  # the host checks the firmware's limits before it sends
    with pytest.raises(DummyarmError, match="OUT_OF_RANGE"):
        link.request(p.SetRate(5), p.Ack)  # and the firmware refuses it all the same
    link.set_rate(100)
    link.set_oversampling(16)
    drain(link)
    s = take(link, 2)[-1]
    assert s.adc_bits == 12 and s.adc == tuple(4 * c for c in COUNTS)
    link.stop()
    link.ping()  # its PONG follows any sample queued before the STOP, however late it is read
    drain(link)
    time.sleep(0.15)
    assert drain(link) == []
    link.start()
    take(link, 3)
    assert link.stats["lost_samples"] == 0  # a pause is not a loss


def test_a_sample_queued_before_stop_and_read_after_its_ack_is_no_loss(emu, link):
    """The device may send samples it had queued before the STOP after its ACK, and the reader
    may hand them over after stop() returned: the pause's seq jump is forgiven at the START's
    ACK, in stream order, so such a straggler neither hides nor invents a loss."""
    last = take(link, 3)[-1]
    link.stop()
    straggler = p.Sample(last.t_device_us % (1 << 32) + 10_000, COUNTS, 10, 0)
    emu.inject(p.encode(straggler, (last.seq + 1) % (1 << 16)))
    time.sleep(0.3)  # the device keeps sampling: seq runs on by ~30 while stopped
    link.ping()  # its PONG comes after the straggler on the line: the straggler is in
    assert [s.seq for s in drain(link)][-1:] == [(last.seq + 1) % (1 << 16)]
    link.start()
    take(link, 3)
    assert link.stats["lost_samples"] == 0


def test_ping_round_trip(emu, link):
    last = take(link, 1)[0]
    r = link.ping()
    assert r.t_host_send_ns < r.t_host_recv_ns
    assert 0 <= r.t_device_us - last.t_device_us < 1_000_000


def test_calibration_table_device_id_and_stats(emu, link):
    assert link.read_calibration().valid == 0
    table = tuple((0.004 + i * 1e-4, -1.0 + i / 7) for i in range(6))
    link.write_calibration(table)
    cal = link.read_calibration()
    assert cal.valid == 1 and cal.format == 1
    for (g, o), (g2, o2) in zip(table, cal.table, strict=True):
        assert math.isclose(g, g2, rel_tol=1e-6) and math.isclose(o, o2, rel_tol=1e-6)
    drain(link)
    assert take(link, 2)[-1].flags & p.SampleFlag.CAL_STORED
    with pytest.raises(DummyarmError, match="OUT_OF_RANGE"):
        link.write_calibration(((math.nan, 0.0),) * 6)
    link.set_device_id(99)
    assert link.info.device_id == 99
    stats = link.get_stats()
    assert stats.samples > 0 and stats.rx_bad_frames == 1  # the refused table
    link.reset_stats()
    assert link.get_stats().rx_bad_frames == 0


def test_garbage_on_the_line_is_counted_and_samples_go_on(emu, link):
    raw = []
    link.raw_tap = raw.append
    take(link, 2)
    for n in (1, 17, 60, 300):
        emu.inject(bytes((i * 37 + 11) % 255 + 1 for i in range(n)) + b"\x00")
        time.sleep(0.02)
    got = take(link, 10)
    assert link.stats["rejected"] == 4
    assert sum(not r.ok for r in raw) == 4
    assert link.stats["lost_samples"] == 0
    assert all(s.adc == COUNTS for s in got)


def test_flipped_bits_lose_samples_that_are_reported_not_invented(emu, link):
    take(link, 2)
    flipped = []

    def flip(wire: bytes) -> bytes:
        if wire[2] != 0x01 or len(flipped) >= 3:  # COBS byte, version, type: samples only
            return wire
        flipped.append(wire)
        bad = bytearray(wire)
        bad[9] ^= 0x10
        return bytes(bad)

    emu.device.line_fault = flip
    wait_for(lambda: len(flipped) == 3, what="three corrupted samples")
    emu.device.line_fault = None
    got = drain(link) + take(link, 3)
    assert link.stats["BAD_CRC"] + link.stats["BAD_COBS"] == 3
    assert link.stats["lost_samples"] == 3 and link.stats["gaps"] >= 1
    lost_seqs = {p.decode_wire(w[:-1]).seq for w in flipped}
    assert lost_seqs.isdisjoint(s.seq for s in got)


def test_unplug_and_replug_keep_the_session(emu, link):
    seen = take(link, 3)
    emu.unplug()
    wait_for(lambda: link.state == "disconnected", what="the link to notice the unplug")
    last = (seen + drain(link))[-1]
    with pytest.raises(DummyarmError, match="disconnected"):
        link.ping()
    time.sleep(0.3)
    emu.replug()
    wait_for(lambda: link.state == "connected", what="reconnection")
    after = take(link, 3)
    assert link.stats["disconnects"] == 1 and link.stats["reconnects"] == 1
    # The samples the device took while unplugged are counted, exactly, and no reset invented.
    assert link.stats["lost_samples"] == emu.samples_lost_unplugged == after[0].seq - last.seq - 1 > 20
    assert link.stats["gaps"] == 1 and link.stats["device_resets"] == 0
    assert link.stats["reconnects_unverified"] == 0 and link.stats["unmatched_replies"] == 0
    assert after[0].t_device_us - last.t_device_us == (after[0].seq - last.seq) * 10_000
    assert link.info.device_id == 23  # handshake repeated after reconnecting
    assert link.stats["device_changed"] == 0


def test_a_frame_half_on_the_line_when_unplugged_is_counted_lost(emu, link, monkeypatch):
    # A pty that takes only part of a write (its buffer nearly full, the host behind) leaves a
    # frame's head on the line and its tail in the bridge: pulled then, that sample is lost
    # too, and the device side's count must say so (the soak bench's one unexplained loss).
    from dummyarm.dummy import emulated_port

    take(link, 3)
    real_write, cut = os.write, []

    def short_write(fd: int, data) -> int:
        if fd != emu._master:
            return real_write(fd, data)
        if cut:  # full from now on, as a pty whose reader fell behind
            raise BlockingIOError
        cut.append(len(data))
        return real_write(fd, bytes(data[:7]))

    monkeypatch.setattr(emulated_port.os, "write", short_write)
    wait_for(lambda: cut, what="a write cut short")
    emu.unplug()
    monkeypatch.setattr(emulated_port.os, "write", real_write)
    wait_for(lambda: link.state == "disconnected", what="the unplug")
    time.sleep(0.2)
    emu.replug()
    wait_for(lambda: link.state == "connected", what="reconnection")
    take(link, 2)
    assert link.stats["lost_samples"] == emu.samples_lost_unplugged > 0


def test_repeated_unplugs_count_every_lost_sample(emu, link):
    """Short and back-to-back gaps: unplugged again as soon as the link has reopened the port,
    often before the device heard it or answered its PING."""
    take(link, 2)
    for pause_s in (0.0, 0.05, 0.25, 0.0):
        emu.unplug()
        wait_for(lambda: link.state == "disconnected", what="unplug")
        time.sleep(pause_s)
        emu.replug()
        wait_for(lambda: link.state == "connected", what="reconnection")
    t_replugged_ns = time.monotonic_ns()
    # Samples from before the first unplug are still queued: read on to one from the last plug.
    while take(link, 1)[0].t_host_ns < t_replugged_ns:
        pass
    assert link.stats["lost_samples"] == emu.samples_lost_unplugged > 0
    assert link.stats["device_resets"] == 0


def test_another_dummy_behind_the_same_port_is_reported(emu, link):
    take(link, 2)
    emu.unplug()
    wait_for(lambda: link.state == "disconnected", what="unplug")
    emu.device.device_id = 77  # a different board on the same cable
    emu.replug(power_cycle=True)
    wait_for(lambda: link.info.device_id == 77, what="the handshake after reconnecting")
    assert link.stats["device_changed"] == 1
    link.set_device_id(78)  # renaming on purpose is not a change of dummy
    assert link.stats["device_changed"] == 1


def run_for(link, device_s: float) -> list:
    """Samples until the device has been up `device_s`: a restarted clock then falls short of
    the host's by more than any PING round trip, whatever the load."""
    got = take(link, 1)
    while got[-1].t_device_us < device_s * 1e6:
        got += take(link, 1)
    return got


class PausableClock:
    """The emulated device's clock: the host's, except that it stands still while paused.

    Paused from the unplug until the link has reconnected, the device takes no sample in
    between, so what it sends first after a power cycle does not depend on how long a loaded
    host takes to reopen the port.
    """

    def __init__(self) -> None:
        self._t0_s, self._paused_at_s, self._paused_for_s = time.monotonic(), None, 0.0

    def __call__(self) -> float:
        now_s = time.monotonic() if self._paused_at_s is None else self._paused_at_s
        return now_s - self._t0_s - self._paused_for_s

    def pause(self) -> None:
        self._paused_at_s = time.monotonic()

    def resume(self) -> None:
        self._paused_for_s += time.monotonic() - self._paused_at_s
        self._paused_at_s = None


def test_power_cycle_replug_counts_one_reset_and_keeps_time_monotonic(tmp_path):
    clock = PausableClock()
    device = DummyDevice(still(COUNTS), device_id=23)
    emu = EmulatedDummy(device, link=tmp_path / "ttyDUMMY", clock=clock)
    with emu, SerialDummyLink(emu.port) as link:
        before = run_for(link, 1.0)[-1]
        clock.pause()
        emu.unplug()
        wait_for(lambda: link.state == "disconnected", what="unplug")
        last = [before, *drain(link)][-1]  # what was still queued when the cable went
        emu.replug(power_cycle=True)  # its boot INFO goes out before the host opens the port
        wait_for(lambda: link.state == "connected", timeout_s=60, what="reconnection")
        clock.resume()
        after = take(link, 3, timeout_s=60)
    assert link.stats["device_resets"] == 1 and link.stats["reconnects_unverified"] == 0
    assert link.stats["lost_samples"] == 0  # a restart is reported as such, not as a loss
    assert [s.seq for s in after] == [0, 1, 2]  # the device's count started again
    assert last.t_device_us < after[0].t_device_us  # the link's time runs on across the restart
    assert after[0].t_device_us < after[1].t_device_us < after[2].t_device_us


def test_a_board_that_resets_on_the_open_is_judged_by_its_boot_info(emu, link):
    """A Mega resets when its port opens and ignores the line for its bootloader's second:
    the reconnect's PINGs go unanswered until the boot INFO says what happened."""
    run_for(link, 0.3)
    emu.unplug()
    wait_for(lambda: link.state == "disconnected", what="unplug")
    drain(link)  # what was still queued when the cable went (at load, a busy reader's backlog)
    emu.device.bootloader_s = 0.8
    emu.replug(power_cycle=True)
    wait_for(lambda: link.stats["device_resets"] == 1, what="the boot INFO")
    after = take(link, 3)
    assert after[0].seq == 0 and link.stats["lost_samples"] == 0
    assert link.stats["device_resets"] == 1 and link.stats["reconnects_unverified"] == 0


def test_file_source_replays_a_capture(emu, link, tmp_path):
    raw = []
    link.raw_tap = raw.append
    drain(link)  # samples that arrived before the tap was set
    got = take(link, 20)
    time.sleep(0.02)
    capture = tmp_path / "capture.bin"
    capture.write_bytes(b"".join(r.data for r in raw))
    replayed = list(FileDummyLink(capture))
    common = {s.seq: s for s in replayed}
    for s in got:
        assert common[s.seq].adc == s.adc and common[s.seq].t_device_us == s.t_device_us


def test_missing_port_says_what_to_do(tmp_path):
    with pytest.raises(DummyarmError, match="no such port"):
        SerialDummyLink(str(tmp_path / "ttyACM9"))


def test_busy_port_says_what_to_do(emu, link):
    with pytest.raises(DummyarmError, match="busy"):
        SerialDummyLink(emu.port)


@pytest.mark.skipif(os.geteuid() == 0, reason="root bypasses file permissions")
def test_permission_denied_mentions_dialout(emu, tmp_path):
    os.chmod(emu.slave_path, 0)
    try:
        with pytest.raises(DummyarmError, match="dialout"):
            SerialDummyLink(emu.port)
    finally:
        os.chmod(emu.slave_path, 0o620)


def test_a_port_without_a_dummy_fails_the_handshake_clearly():
    master, slave = os.openpty()
    try:
        with pytest.raises(DummyarmError, match="no dummy answered"):
            SerialDummyLink(os.ttyname(slave), handshake_timeout_s=0.6)
    finally:
        os.close(master)
        os.close(slave)


def test_handshake_waits_out_a_device_that_is_still_booting(tmp_path):
    """A Mega resets when its port opens and answers only after its bootloader: ask again."""
    with EmulatedDummy(DummyDevice(still(COUNTS), device_id=5, bootloader_s=0.8)) as emu:
        t0 = time.monotonic()
        with SerialDummyLink(emu.port) as link:
            assert link.info.device_id == 5
            assert time.monotonic() - t0 > 0.7
            assert take(link, 2)[0].t_device_us == 10_000  # micros() starts with the sketch
