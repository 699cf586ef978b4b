"""The twin's bench over every wire path: a normal session the estimators read, meeting the targets.

Each case is a `dummyarm twin run` (lock-step, time-compressed law): the dummy on a real pty
(the emulated device or the real firmware in simavr), the robot over real UDP (FRI) or CAN
(udp_multicast, slcan over a socat pty pair), recorded by dummyarm.capture.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from dummyarm.dummy import simavr
from dummyarm.estimate.api import estimate
from dummyarm.session.reader import load, load_grasp_path, load_truth
from dummyarm.twin.bench import CLOCK_EPOCH_NS, BenchOptions
from dummyarm.twin.run import RunConfig, run

from tests.support.capture_helpers import device_us_of

# Time-compressed law: the quasi-static motion gives the same path (docs/twin.md) in seconds.
TEST_SPEED_FRACTION = 0.4

CASES = {
    "fri+emulated": BenchOptions(robot_link="fri", dummy_link="emulated", fri_send_period_ms=4),
    "can-udp+emulated": BenchOptions(robot_link="can", can_interface="udp_multicast", seed=1),
    "can-slcan+emulated": BenchOptions(robot_link="can", can_interface="slcan", seed=2),
    "fri+firmware": BenchOptions(robot_link="fri", dummy_link="firmware", seed=3),
}


@pytest.fixture(scope="module", params=list(CASES))
def session(request, tmp_path_factory):
    options = CASES[request.param]
    if options.dummy_link == "firmware" and simavr.missing_binaries():
        reason = "the firmware-in-the-loop path needs `make firmware sim`"
        if os.environ.get("CI") == "true":
            pytest.fail(reason)
        pytest.skip(reason)
    out = tmp_path_factory.mktemp(request.param.replace("+", "_")) / "session"
    cfg = RunConfig(300.0, 200.0, bench=options, speed_fraction=TEST_SPEED_FRACTION, write_rrd=False)
    return request.param, options, run(cfg, out)


def test_a_complete_session_with_nothing_lost(session):
    _, options, result = session
    meta = json.loads((result.out_dir / "meta.json").read_text())
    assert meta["ended_cleanly"] and not meta["problems"], (meta["problems"], meta["events"][-5:])
    sim_s = result.trajectories.t_s[-1]
    counts = meta["counts"]
    assert counts["dummy_samples"] == pytest.approx(sim_s * 100, abs=3)  # every 100 Hz sample
    robot_hz = 1000 / options.fri_send_period_ms if options.robot_link == "fri" else options.can_rate_hz
    # one per send period, give or take the messages around the start and the end of the run
    assert counts["robot_samples"] == pytest.approx(sim_s * robot_hz, abs=5)
    assert meta["dummy"]["stats"].get("lost_samples", 0) == 0
    assert meta["dummy"]["stats"].get("rejected", 0) == 0


def test_dummy_stamps_are_within_the_stated_bound_against_the_true_instants(session):
    # In lock-step the host clock is the simulation clock from CLOCK_EPOCH_NS on, and both
    # dummies count their microseconds on it from 0 (the emulated device's clock, the firmware's
    # micros() from the harness's reset): a sample's true host time is its t_us on that epoch.
    _, _, result = session
    s = load(result.out_dir)
    err_ms = (s.dummy.t_ns - (CLOCK_EPOCH_NS + device_us_of(s) * 1000)) * 1e-6
    sync = s.meta["dummy"]["sync"]
    within = float(np.mean(np.abs(err_ms) <= sync["uncertainty_s"] * 1e3))
    bound_ms = sync["uncertainty_s"] * 1e3
    p99_ms = np.quantile(np.abs(err_ms), 0.99)
    print(f"dummy: p99 |err| {p99_ms:.3f} ms, bound {bound_ms:.3f} ms covers {within:.2%} of {err_ms.size}")
    assert err_ms.size > 1000 and within >= 0.99


def test_truth_is_in_the_sessions_sagittal_frame(session):
    _, _, result = session
    truth = load_truth(result.out_dir)
    assert (truth.l1_mm, truth.l2_mm) == (300.0, 200.0)
    # the elbow from the sensed joints (eq. 30) is where the twin's elbow really was
    doc = json.loads((result.out_dir / "truth.json").read_text())
    assert abs(doc["shoulder_y_mm"]) < 1.0  # the shoulder lies in S
    first_elbow = truth.elbow_xz_mm[0]
    assert first_elbow == pytest.approx(doc["elbow_xz_mm"][1], abs=3.0)


def test_hough_transform_meets_the_targets_on_the_papers_path(session):
    _, _, result = session
    est = estimate(load_grasp_path(result.out_dir), "ht")
    assert abs(est.l2_mm - 200.0) <= 2.0
    assert abs(est.l1_mm - 300.0) <= 10.0


def test_joint_fit_is_tighter(session):
    _, _, result = session
    est = estimate(load_grasp_path(result.out_dir), "fit")
    assert abs(est.l2_mm - 200.0) <= 1.0
    assert abs(est.l1_mm - 300.0) <= 5.0
