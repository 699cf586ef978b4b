"""The layer between a motion's target and the reply: bounded in controller time, never catching up."""

from __future__ import annotations

import time

import numpy as np
from dummyarm.identify import safety

LIMIT = np.array([0.04, 0.04, 0.05, 0.06, 0.06, 0.08, 0.08])


def test_a_target_far_ahead_is_reached_at_the_limit_along_its_direction():
    bound = safety.SpeedBound(LIMIT)
    bound.start(np.zeros(7))
    target = np.array([1.0, -0.5, 0.2, 0.0, 0.0, 0.3, 0.0])
    q = np.zeros(7)
    for _ in range(100):
        new = bound.bound(target, 0.01)
        assert np.all(np.abs(new - q) <= LIMIT * 0.01 * (1 + 1e-12))
        q = new
    assert bound.limited == 100
    assert np.allclose(q / np.linalg.norm(q), target / np.linalg.norm(target))


def test_small_steps_pass_unchanged_and_zero_time_moves_nothing():
    bound = safety.SpeedBound(LIMIT)
    bound.start(np.zeros(7))
    small = LIMIT * 0.005
    assert np.allclose(bound.bound(small, 0.01), small)
    assert np.allclose(bound.bound(small + 1.0, 0.0), small)  # no time: no motion
    assert bound.limited == 1


def test_a_stalled_host_gets_one_step_of_time_not_the_stall():
    # 8 s since the last step: the motion is given 5 periods, as for a late message
    assert safety.step_dt_s(8_000_000_000, 0, 10) == 0.05
    assert safety.step_dt_s(10_000_000, 0, 10) == 0.01
    assert safety.step_dt_s(0, 10_000_000, 10) == 0.0  # never backwards
    # a message taken 8 s after it arrived is a backlog's: it moves nothing
    assert not safety.is_fresh(8_000_000_000, 0)
    assert safety.is_fresh(8_000_000_000, 7_990_000_000)


def test_the_stall_watch_reports_a_gap_of_the_loop_as_the_hosts():
    watch = safety.StallWatch()
    assert watch.tick() is None
    time.sleep(safety.HOST_STALL_S + 0.1)  # at least this long, however busy the machine
    stall = watch.tick()
    assert stall is not None and stall.duration_s >= safety.HOST_STALL_S + 0.1
    assert watch.stalls == [stall]
