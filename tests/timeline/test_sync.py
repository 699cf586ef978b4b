"""ClockSync against a known device clock with injected latency jitter and drift."""

from __future__ import annotations

import math

import numpy as np
import pytest
from dummyarm.timeline.sync import ClockSync

H0_S = 1234.5  # host time at device power-up


def run(drift_ppm, jitter_s, floor_s=0.001, pings=True, seconds=60, rate_hz=100, seed=1, burst_at=None):
    """Feed a ClockSync as a link would; return it and (device time, true host time) pairs."""
    rng = np.random.default_rng(seed)
    sync = ClockSync()
    rate = 1.0 + drift_ppm * 1e-6
    t_dev = np.arange(1, seconds * rate_hz) / rate_hz
    true_host = H0_S + t_dev / rate
    latency = floor_s + rng.exponential(jitter_s / 3, t_dev.size).clip(0, jitter_s)
    if burst_at is not None:  # a whole second of frames delayed (a stalled USB hub)
        latency[(t_dev > burst_at) & (t_dev < burst_at + 1.5)] += 0.05
    for k, (d, h) in enumerate(zip(t_dev, true_host + latency, strict=True)):
        sync.observe(d, h)
        if pings and k % rate_hz == 50:
            send = true_host[k] + 0.002
            up, down = floor_s + rng.exponential(jitter_s / 3, 2).clip(0, jitter_s)
            sync.observe_round_trip(send, (send + up - H0_S) * rate, send + up + down)
    return sync, t_dev, true_host


def errors(sync, t_dev, true_host, last_s=30):
    tail = t_dev > t_dev[-1] - last_s
    return np.array([sync.to_host(d) for d in t_dev[tail]]) - true_host[tail]


@pytest.mark.parametrize("drift_ppm", [-1000, 0, 250, 1000])
@pytest.mark.parametrize("jitter_s", [0.001, 0.016])
def test_with_round_trips_mapped_times_are_within_a_millisecond(drift_ppm, jitter_s):
    sync, t_dev, true_host = run(drift_ppm, jitter_s)
    err = errors(sync, t_dev, true_host)
    assert np.percentile(np.abs(err), 99) < 1e-3
    q = sync.quality()
    assert abs(q.drift_ppm - drift_ppm) < 30
    assert q.round_trips > 0 and q.windows == 30
    assert np.isfinite(q.uncertainty_s) and q.uncertainty_s < 2e-3


def test_one_way_only_keeps_the_latency_floor_as_bias():
    sync, t_dev, true_host = run(500, 0.008, floor_s=0.002, pings=False)
    err = errors(sync, t_dev, true_host)
    assert abs(np.median(err) - 0.002) < 5e-4  # the floor, nothing of the 8 ms jitter
    assert np.ptp(err) < 1e-3
    assert sync.quality().min_round_trip_s is None


def test_naive_receive_times_are_far_worse():
    sync, t_dev, true_host = run(1000, 0.016)
    rng = np.random.default_rng(1)
    naive = 0.001 + rng.exponential(0.016 / 3, t_dev.size).clip(0, 0.016)
    assert np.mean(np.abs(errors(sync, t_dev, true_host))) * 5 < np.mean(naive)


def test_a_burst_of_late_frames_does_not_pull_the_line():
    sync, t_dev, true_host = run(0, 0.004, burst_at=45.0)
    assert np.percentile(np.abs(errors(sync, t_dev, true_host)), 99) < 1e-3


def test_to_device_inverts_to_host():
    sync, t_dev, _ = run(800, 0.004)
    for d in (t_dev[0], t_dev[-1], 100.0):
        assert sync.to_device(sync.to_host(d)) == pytest.approx(d, abs=1e-9)


def test_estimate_is_available_from_the_first_frame():
    sync = ClockSync()
    assert not sync.ready
    sync.observe(0.01, 5.013)
    assert sync.ready and sync.to_host(0.01) == pytest.approx(5.013)


def test_quality_says_unknown_until_there_is_a_fit():
    sync = ClockSync()
    sync.observe(0.01, 5.013)
    q = sync.quality()
    assert q.spread_s == math.inf and q.uncertainty_s == math.inf
