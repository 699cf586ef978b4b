"""DeviceTimeline against a known device clock: latency jitter, drift, and every hostile case the
capture meets (jumped, stale, repeated, backlog at open, a real reset). Stamps are compared with
the true host time of each device instant."""

from __future__ import annotations

import numpy as np
import pytest
from dummyarm.timeline import BACKLOG, OK, QUARANTINED, DeviceTimeline

NS = 1_000_000_000


def stream(seconds=10.0, rate_hz=1000.0, drift_ppm=80.0, offset_s=1234.5, seed=0):
    """(device ns, true host ns, receive ns): latency 50 us + exponential jitter of 0.3 ms."""
    rng = np.random.default_rng(seed)
    true_h = np.arange(0, seconds, 1 / rate_hz) + 10.0
    t_dev = (true_h - offset_s * 0 + offset_s) * (1 + drift_ppm * 1e-6)
    recv = true_h + 50e-6 + rng.exponential(0.3e-3, len(true_h))
    return [
        (round(d * NS), round(h * NS), round(r * NS)) for d, h, r in zip(t_dev, true_h, recv, strict=True)
    ]


def run(samples, **kw):
    tl = DeviceTimeline(**kw)
    placed = []
    for i, (t, _h, r) in enumerate(samples):
        placed += tl.feed(i, t, r)
    placed += tl.flush()
    return tl, sorted(placed, key=lambda p: p.item)


def errors_ms(placed, samples, after_s=1.0):
    t0 = samples[0][1]
    return np.array(
        [
            (p.stamp_ns - samples[p.item][1]) * 1e-6
            for p in placed
            if p.verdict == OK and samples[p.item][1] - t0 >= after_s * NS
        ]
    )


def assert_bounds_hold(tl, placed, samples, truth=None):
    """Every phase from the first sample: >= 99 % of stamps within their own stated bound, and
    within the session's (quality().uncertainty_s); and the session's bound is finite."""
    truth = truth or samples
    ok = [p for p in placed if p.verdict == OK]
    err = np.array([abs(p.stamp_ns - truth[p.item][1]) * 1e-9 for p in ok])
    bound = np.array([p.bound_s for p in ok])
    session = tl.quality().uncertainty_s
    assert np.isfinite(session)
    assert np.mean(err <= bound) >= 0.99, f"{np.mean(err <= bound):.4f} within their own bounds"
    assert np.mean(err <= session) >= 0.99, f"{np.mean(err <= session):.4f} within {session * 1e3:.3f} ms"
    return err, bound


def test_clean_stream_is_accepted_whole_and_its_bound_holds():
    samples = stream()
    tl, placed = run(samples)
    assert [p.verdict for p in placed].count(OK) == len(samples)
    err = errors_ms(placed, samples)
    q = tl.quality()
    assert np.quantile(np.abs(err), 0.99) <= 2.0
    assert_bounds_hold(tl, placed, samples)
    assert q.uncertainty_now_s <= q.uncertainty_s <= q.uncertainty_max_s
    assert q.drift_ppm == pytest.approx(80.0, abs=20.0)


@pytest.mark.parametrize("drift_ppm", [5000.0, -5000.0, 300.0])
def test_the_bound_holds_from_the_first_sample_before_the_drift_is_fitted(drift_ppm):
    # A Mega's resonator at the edge of its tolerance, 100 Hz, USB-like jitter: in the first two
    # seconds no slope is fitted yet, and the flat line is wrong by the drift times the time since
    # the minima it rests on. The stated bound must say so, not only the final fit's wobble.
    samples = stream(4.0, rate_hz=100.0, drift_ppm=drift_ppm, seed=5)
    tl, placed = run(samples)
    err, bound = assert_bounds_hold(tl, placed, samples)
    first = np.array([samples[p.item][1] - samples[0][1] < 2 * NS for p in placed if p.verdict == OK])
    print(f"drift {drift_ppm:+g} ppm: first 2 s max err {err[first].max() * 1e3:.3f} ms, "
          f"bound {bound[first].min() * 1e3:.3f}..{bound[first].max() * 1e3:.3f} ms; "
          f"session {tl.quality().uncertainty_s * 1e3:.3f} ms")  # fmt: skip


def verdicts(placed):
    return {v: [p.item for p in placed if p.verdict == v] for v in (OK, QUARANTINED, BACKLOG)}


def test_one_jumped_stamp_is_quarantined_and_moves_nothing():
    samples = stream(4.0)
    for i, dt in ((1500, 100 * NS), (2500, -100 * NS), (3000, 2_000_000)):  # +100 s, -100 s, +2 ms
        t, h, r = samples[i]
        samples[i] = (t + dt, h, r)
    tl, placed = run(samples)
    v = verdicts(placed)
    assert v[QUARANTINED] == [1500, 2500, 3000]
    assert tl.segments == 0
    assert np.quantile(np.abs(errors_ms(placed, samples)), 0.99) <= 2.0
    assert_bounds_hold(tl, placed, samples)


def test_a_stale_replay_interleaved_with_the_live_stream_is_quarantined():
    live = stream(6.0)
    old = stream(1.0, offset_s=1234.5 - 197.0, seed=3)[:20]  # 20 datagrams of an earlier session
    mixed = list(live)
    for k, (t, _h, _r) in enumerate(old):
        at = 2000 + 50 * k
        mixed.insert(at + k, (t, mixed[at + k][1], mixed[at + k][2]))
    tl, placed = run(mixed)
    stale = {2000 + 51 * k for k in range(20)}
    assert set(verdicts(placed)[QUARANTINED]) == stale
    assert tl.segments == 0
    assert np.quantile(np.abs(errors_ms(placed, mixed)), 0.99) <= 2.0
    assert_bounds_hold(tl, placed, mixed)


def test_repeated_stamps_are_quarantined_and_a_clock_that_resumes_late_is_a_new_segment():
    samples = stream(6.0)
    frozen = samples[1000][0]
    for i in range(1000, 1044):  # the controller waiting for MONITORING_READY: one timestamp
        samples[i] = (frozen, samples[i][1], samples[i][2])
    lag = samples[1044][0] - frozen - 1_000_000  # then its clock goes on from where it stood
    samples[1044:] = [(t - lag, h, r) for t, h, r in samples[1044:]]
    tl, placed = run(samples)
    # one of the 44 is kept in each segment's sense at most; the rest share a stamp that cannot be true
    assert 42 <= len(verdicts(placed)[QUARANTINED]) <= 43
    assert {p.reason for p in placed if p.verdict == QUARANTINED} == {"repeated device timestamp"}
    assert tl.segments == 1
    truth_shifted = [(t, h - (lag if i >= 1044 else 0), r) for i, (t, h, r) in enumerate(samples)]
    # In the new segment truth is where the device clock maps now; error is judged per segment.
    err = errors_ms([p for p in placed if p.segment == 1], truth_shifted)
    assert len(err) and np.quantile(np.abs(err), 0.99) <= 2.0 + lag * 1e-6
    assert_bounds_hold(tl, placed, samples)  # truth: the true host times


def test_a_backlog_at_open_is_returned_as_backlog_and_never_fitted():
    samples = stream(10.0, rate_hz=100.0)
    line_s = 0.5e-3  # 300 queued samples drain at the line's rate, half a millisecond each
    first_live = 300
    r0 = samples[first_live][2]
    for i in range(first_live):
        t, h, _ = samples[i]
        samples[i] = (t, h, r0 - round((first_live - i) * line_s * NS))
    tl, placed = run(samples)
    v = verdicts(placed)
    assert len(v[BACKLOG]) >= first_live - 30 and max(v[BACKLOG]) < first_live
    assert not v[QUARANTINED]
    assert abs(tl.quality().drift_ppm - 80.0) < 50.0
    assert np.quantile(np.abs(errors_ms(placed, samples)), 0.99) <= 2.0
    assert_bounds_hold(tl, placed, samples)


def test_a_device_reset_starts_a_new_segment_and_loses_no_sample():
    samples = stream(6.0)
    reset = 3000
    base = samples[reset][0] - 500_000_000  # the clock starts again, 0.5 s in
    samples[reset:] = [(t - base, h, r) for t, h, r in samples[reset:]]
    samples = samples[: reset - 300] + samples[reset:]  # silent while it reboots
    tl, placed = run(samples)
    assert tl.segments == 1
    v = verdicts(placed)
    assert not v[QUARANTINED] and len(v[OK]) == len(samples)


@pytest.mark.parametrize("i", [35, 65, 300, 399])
def test_a_sample_held_up_by_a_stall_is_placed_by_the_model_in_the_opening_as_later(i):
    # A loaded host reads the port 25 ms late: the sample sent then waits 25 ms, the next ones
    # less. While the stream opens (0.35 s, 0.65 s), later (3 s) and as the stream ends (the last
    # sample: nothing follows it), that is a delay, not a wrong clock and not a backlog.
    samples = stream(4.0, rate_hz=100.0, drift_ppm=300.0, seed=2)
    read_ns = samples[i][2] + 25_000_000
    for k in range(i, min(i + 3, len(samples))):
        t, h, r = samples[k]
        samples[k] = (t, h, max(r, read_ns + (k - i) * 50_000))
    tl, placed = run(samples)
    v = verdicts(placed)
    assert not v[QUARANTINED] and not v[BACKLOG], {p.item: p.reason for p in placed if p.verdict != OK}
    assert np.quantile(np.abs(errors_ms(placed, samples)), 0.99) <= 2.0
    assert_bounds_hold(tl, placed, samples)


@pytest.mark.parametrize("wait_s", [0.0, 1.5])
def test_a_stream_that_answers_pings_opens_once_a_round_trip_measured_its_latency(wait_s):
    # The firmware stamps micros() at its sampling tick; conversions and the frame on the wire
    # put 2.7 ms between that and the host, more than a USB link's 1 ms floor. Only a round trip
    # (one each second, PONGs 0.2 ms each way) measures it: stamps placed before one came are
    # off by it and their bound does not say so, unless the opening waits for it. (A PONG does not
    # see the conversions, so the stamps stay off by them: the bound must carry what it cannot see.)
    samples = [(t, h, r + 2_650_000) for t, h, r in stream(4.0, rate_hz=100.0, drift_ppm=300.0, seed=4)]
    tl = DeviceTimeline(round_trip_wait_s=wait_s)
    placed, pings = [], iter(range(1, 4))
    next_ping_s = next(pings)
    for i, (t, h, r) in enumerate(samples):
        if (h - samples[0][1]) * 1e-9 >= next_ping_s:  # a PONG answered at this sample's instant
            tl.observe_round_trip(h - 200_000, t, h + 200_000)
            next_ping_s = next(pings, 99)
        placed += tl.feed(i, t, r)
    placed += tl.flush()
    ok = [p for p in placed if p.verdict == OK]
    err = np.array([abs(p.stamp_ns - samples[p.item][1]) * 1e-9 for p in ok])
    within = np.mean(err <= np.array([p.bound_s for p in ok]))
    print(f"wait {wait_s} s: first stamp's error {err[0] * 1e3:.3f} ms, {within:.2%} within their bounds")
    assert len(ok) == len(samples)
    if wait_s:
        assert within >= 0.99
    else:  # what the wait is for
        assert within < 0.99


def loaded(samples, share_late, on_time=(), busy_until_s=1.6, seed=7):
    """The host busy: every sample read 4 ms + exponential(2 ms) late while the stream opens (to
    `busy_until_s`), and `share_late` of them after it (the load comes and goes), but those in
    `on_time`."""
    rng = np.random.default_rng(seed)
    t0 = samples[0][1]
    out = []
    for i, (t, h, r) in enumerate(samples):
        late = (h - t0) * 1e-9 < busy_until_s or rng.random() < share_late
        late = late and i not in on_time
        extra_s = 4e-3 + rng.exponential(2e-3) if late else 0.0
        out.append((t, h, r + round(extra_s * NS)))
    return out


@pytest.mark.parametrize("share_late", [0.0, 0.5, 0.9])
def test_a_host_loaded_while_the_stream_opens_loses_no_sample_and_still_refuses_a_wrong_stamp(share_late):
    # The dummy's stream at 100 Hz opens after 1.5 s without a usable round trip (a loaded host's
    # round trips are long); every delay it opens on carries the load's 4+ ms, so the line rests
    # 4 ms too high and the first sample read on time comes 4 ms below it. That is latency the
    # line carried, not a stamp from the future: nothing is quarantined and no segment begins.
    # Two stamps are wrong all the same, both read on time: bit 14 of the microsecond clock
    # flipped (+16.4 ms: below the line by less than `step_s`, so held for a second sample that
    # never comes), and +100 ms.
    wrong = {300: 16_384_000, 400: 100_000_000}
    samples = loaded(stream(6.0, rate_hz=100.0, drift_ppm=300.0, seed=8), share_late, on_time=wrong)
    for i, dt in wrong.items():
        t, h, r = samples[i]
        samples[i] = (t + dt, h, r)
    tl = DeviceTimeline(counter_mod=1 << 16, round_trip_wait_s=1.5)
    placed = []
    for i, (t, _h, r) in enumerate(samples):
        placed += tl.feed(i, t, r, counter=i)
    placed = sorted(placed + tl.flush(), key=lambda p: p.item)
    v = verdicts(placed)
    assert v[QUARANTINED] == [300, 400], {p.item: p.reason for p in placed if p.verdict == QUARANTINED}
    assert {p.reason.split(" s ")[-1] for p in placed if p.verdict == QUARANTINED} == {
        "ahead of the clock model"
    }
    assert tl.segments == 0 and not v[BACKLOG]
    # once the line came down, stamps are placed as on an idle host
    assert np.quantile(np.abs(errors_ms(placed, samples, after_s=2.5)), 0.99) <= 2.0


def stalled_reader(samples, stall_at_s, stall_s, per_read):
    """The reader stalled from `stall_at_s` for `stall_s`: what arrived meanwhile waits in the
    port's buffer and is read from the stall's end on, `per_read` samples a read (a 4 KiB serial
    buffer holds 150 frames; a socket gives one datagram a read), 50 us a read, while the samples
    that come on join the queue until it is drained."""
    t0 = samples[0][1]
    stall_ns, resume_ns = t0 + round(stall_at_s * NS), t0 + round((stall_at_s + stall_s) * NS)
    out, free_ns, in_read = [], 0, 0
    for t, h, r in samples:
        if r < stall_ns:
            out.append((t, h, r))
            continue
        read_ns = max(r, resume_ns, free_ns)
        if read_ns == free_ns and in_read < per_read:  # in the read just made
            read_ns, in_read = out[-1][2], in_read + 1
        else:
            free_ns, in_read = read_ns + 50_000, 1
        out.append((t, h, read_ns))
    return out


@pytest.mark.parametrize(("rate_hz", "per_read"), [(100.0, 150), (1000.0, 1)])
@pytest.mark.parametrize("stall_at_s", [0.4, 1.5, 2.5, 3.4, 6.0])
def test_a_reader_stalled_for_seconds_as_or_soon_after_the_stream_opened_loses_no_sample(
    stall_at_s, rate_hz, per_read
):
    # identify SIGSTOPped (a laptop's stall) for 8 s: the device's samples of those seconds wait in
    # the port's buffer and are read in one go, each with the stall's delay less its own age. Those
    # read on time after it were quarantined as "ahead of the clock model" and a clock jump was
    # declared, when the stall came within a few seconds of the stream's opening: the backlog's
    # delays had tilted the line up towards them (main: 7-156 samples in the two-process test).
    # Each read's first sample of the backlog still made a window minimum seconds high (1.5-6 s),
    # the line opened on the backlog's first read while the stream still opened (0.4 s), and a
    # backlog read one datagram at a time, taking longer than `confirm_s`, passed for a clock jump.
    samples = stream(16.0, rate_hz=rate_hz, drift_ppm=200.0, seed=3)
    tl, placed = run(stalled_reader(samples, stall_at_s, 8.0, per_read), counter_mod=None)
    v = verdicts(placed)
    assert not v[QUARANTINED], {p.item: p.reason for p in placed if p.verdict == QUARANTINED}
    assert tl.segments == 0 and not v[BACKLOG]
    assert np.quantile(np.abs(errors_ms(placed, samples, after_s=stall_at_s + 9.0)), 0.99) <= 2.0
