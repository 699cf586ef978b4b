"""Frames with a valid CRC whose content the firmware can never send, from an emulated dummy on a
real pty: refused as ground truth and counted by reason, never a traceback; seq jumps longer than
the time allows are discontinuities, not loss; an EEPROM table outside physical bounds is passed
over for the nominal constants, and said so."""

import dataclasses
import math
import time

import numpy as np
from dummyarm.capture.replay import replay
from dummyarm.dummy.calibration import nominal
from dummyarm.dummy.protocol import Sample
from dummyarm.session.reader import load

from tests.support.capture_helpers import SessionWatch, at_least, capture
from tests.support.waits import EVENT_WAIT_S

FRAME_BYTES = 26  # a SAMPLE on the wire


def tamper(bench, edits, after_s, every=1, session=None):
    """From `after_s` after the capture's session in `session` has started on, replace every
    `every`-th sample frame the device queues by `edits[i](frame, seq) -> (frame, seq)` in turn;
    returns the list of seqs it sent so. Armed on the bench's start instead, a loaded host sent the
    first edit before the session began: its decoder counted it, its raw bytes were not recorded
    (`before_session`), and replay counted one fewer."""
    device = bench.emulated_dummy.device
    queue_frame = device._queue
    sent, start, todo = [], [None], list(edits)
    seen = [0]

    def hook(frame, seq, *, droppable):
        if isinstance(frame, Sample) and start[0] is not None and todo:
            seen[0] += 1
            if seen[0] % every == 0:
                frame, wire_seq = todo[0](frame, seq)
                if queue_frame(frame, wire_seq, droppable=droppable):
                    todo.pop(0)
                    sent.append(seq)
                    return True
                return False
        return queue_frame(frame, seq, droppable=droppable)

    device._queue = hook

    def arm(_bench):
        deadline = time.monotonic() + EVENT_WAIT_S
        while session is not None and not SessionWatch(session).started() and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(after_s)
        start[0] = True

    return sent, arm


def explained_loss(bench) -> int:
    """Samples the emulated line itself lost (device transmit drops, the bridge's overflow)."""
    return bench.emulated_dummy.device.stats["tx_dropped"] + math.ceil(
        bench.emulated_dummy.lost_bytes / FRAME_BYTES
    )


def test_samples_the_firmware_cannot_send_are_refused_and_counted_by_reason(tmp_path):
    edits = [
        lambda f, s: (dataclasses.replace(f, adc_bits=9), s),  # crashed capture: negative shift
        lambda f, s: (dataclasses.replace(f, adc_bits=255), s),  # was recorded as the bare offset
        lambda f, s: (dataclasses.replace(f, adc=(65535, *f.adc[1:])), s),  # was 16 690 deg
        lambda f, s: (dataclasses.replace(f, adc_bits=11, adc=(2047, *f.adc[1:])), s),  # x4 tops at 2046
    ]
    state = {}

    def during(bench):
        sent, arm = tamper(bench, edits, 0.0, every=7, session=tmp_path / "s")
        state["sent"] = sent
        arm(bench)

    result = capture(tmp_path / "s", "fri", until=at_least(dummy_samples=200), during=during)
    assert len(state["sent"]) == 4
    stats = result.meta["dummy"]["stats"]
    assert stats["impossible_adc_bits"] == 2 and stats["impossible_counts"] == 2
    assert not result.ended_cleanly
    line = next(p for p in result.problems if "firmware cannot send" in p)
    assert line.startswith("dummy: 4 samples") and "2 with adc_bits other than 10, 11, 12" in line
    session = load(tmp_path / "s")
    assert np.all(np.abs(session.dummy.angles_rad) < 2 * np.pi)  # none became a joint angle
    assert session.dummy.t_ns.size > 100
    report = replay(tmp_path / "s")
    assert report.ok, report.mismatches
    assert report.counts["serial_impossible_adc_bits"] == 2
    assert report.counts["serial_impossible_counts"] == 2


def test_seq_jumps_longer_than_the_time_allows_are_not_loss(tmp_path):
    n = 20
    state = {}

    def during(bench):
        state["bench"] = bench
        jump = [lambda f, s: (f, (s + 30_000) & 0xFFFF)] * n
        sent, arm = tamper(bench, jump, 0.3, every=4, session=tmp_path / "j")
        state["sent"] = sent
        arm(bench)

    result = capture(tmp_path / "j", "fri", until=at_least(dummy_samples=250), during=during)
    assert len(state["sent"]) == n
    stats = result.meta["dummy"]["stats"]
    # Before: every jump counted 29 999 lost ("lost 600000" in 8 s). Now only what the line lost.
    assert stats.get("lost_samples", 0) <= explained_loss(state["bench"])
    assert stats["seq_discontinuities"] == n
    assert any("sample counter jumped 20 time(s)" in p for p in result.problems)
    assert not result.ended_cleanly


def test_an_eeprom_table_outside_physical_bounds_is_passed_over_and_said(tmp_path):
    table = list(nominal().table())
    table[2] = (1e30, 0.0)  # shoulder_flexion: was recorded as 3e34 deg
    result = capture(tmp_path / "e", None, until=at_least(dummy_samples=80), cal_table=tuple(table))
    calibration = result.meta["dummy"]["calibration"]
    assert calibration["source"] == "nominal"
    assert "outside physical bounds: joint shoulder_flexion has a gain of 1e+30" in calibration["refused"][0]
    assert not result.ended_cleanly
    assert any("EEPROM table is outside physical bounds" in p for p in result.problems)
    angles = load(tmp_path / "e").dummy.angles_rad
    assert angles.size and np.all(np.abs(angles) < 2 * np.pi)


def test_the_link_follows_a_counter_that_really_moved(tmp_path):
    """A jump that the next sample continues is the counter moving (not an outlier): the run
    follows it after one discontinuity, and nothing is counted lost."""
    from collections import Counter

    from dummyarm.dummy.links.samples import SampleAssembler

    stats = Counter()
    a = SampleAssembler(stats)
    a.period_us = 10_000
    t_host = 10**12
    seqs = [1, 2, 3, 30_003, 30_004, 30_005, 30_006]
    out = [a.sample(s, Sample(10_000 * i, (500,) * 6, 10, 0), t_host + i * 10**7) for i, s in enumerate(seqs)]
    assert all(o is not None for o in out)
    assert stats["seq_discontinuities"] == 1 and stats["lost_samples"] == 0
    # ...while a real gap that the host's time covers is loss, as before.
    a.sample(30_106, Sample(10_000 * 107, (500,) * 6, 10, 0), t_host + 107 * 10**7)
    assert stats["lost_samples"] == 99 and stats["seq_discontinuities"] == 1
    # A raw file's frames carry decode times, not arrivals: there seq alone is the evidence.
    file_stats = Counter()
    f = SampleAssembler(file_stats, receive_times=False)
    for i, s in enumerate([1, 2, 30_003]):
        f.sample(s, Sample(10_000 * i, (500,) * 6, 10, 0), t_host)
    assert file_stats["lost_samples"] == 30_000 and file_stats["seq_discontinuities"] == 0
