"""The stop rules: force from joint torques, the workspace, and what "determined" needs."""

from __future__ import annotations

import dataclasses

import numpy as np
from dummyarm import params as hw
from dummyarm.identify import limits
from dummyarm.robot import kinematics
from dummyarm.robot.kinematics import TcpTransform

from tests.support.snapshots import determined_snapshot

Q = np.radians([-99.0, 40.0, 10.0, -102.0, 12.0, 36.0, -99.0])
RULES = limits.StopRules.for_arm(hw.load())
LIFTED = determined_snapshot(
    l1_halfwidth_mm=4.0,
    l2_halfwidth_mm=0.5,
    elbow_travel_mm=60.0,
    q1_deg=15.0,
    q2_deg=100.0,
    shoulder_xz_mm=(-500.0, -50.0),
    elbow_xz_mm=(-210.0, 30.0),
    grasp_xz_mm=(-250.0, 220.0),
    shoulder_halfwidth_mm=4.0,
)


def test_the_grasp_force_is_recovered_from_the_joint_torques_it_causes():
    tcp = TcpTransform()
    force = np.array([12.0, -3.0, 35.0])
    tau = kinematics.jacobian(Q, tcp).T @ np.concatenate([force, np.zeros(3)])
    assert np.allclose(limits.grasp_force_n(Q, tau, tcp), force, atol=1e-9)


def test_determined_needs_the_interval_the_moved_elbow_and_human_lengths():
    assert limits.determined(LIFTED, RULES)
    assert not limits.determined(dataclasses.replace(LIFTED, l1_halfwidth_mm=5.5), RULES)
    assert not limits.determined(dataclasses.replace(LIFTED, l2_halfwidth_mm=6.0), RULES)
    assert not limits.determined(dataclasses.replace(LIFTED, shoulder_halfwidth_mm=5.5), RULES)
    # a tight interval about a nonsense length before the elbow moved is not a determined arm
    early = dataclasses.replace(LIFTED, l1_mm=1100.0, l1_halfwidth_mm=0.01, elbow_travel_mm=0.2)
    assert not limits.determined(early, RULES)
    assert not limits.determined(dataclasses.replace(LIFTED, elbow_travel_mm=5.0), RULES)
    assert not limits.determined(dataclasses.replace(LIFTED, flagged_determined=False), RULES)


def test_the_arm_range_is_checked_only_once_the_shoulder_is_known():
    assert limits.joint_range_violation(LIFTED, RULES) is None
    high = dataclasses.replace(LIFTED, q2_deg=142.0)  # params.toml: elbow flexion up to 145
    assert "elbow flexion" in limits.joint_range_violation(high, RULES)
    assert limits.joint_range_violation(dataclasses.replace(high, elbow_travel_mm=1.0), RULES) is None


def test_workspace_is_the_line_box_plus_margins():
    offset = (-512.0, 512.0)
    assert limits.workspace_violation(np.array([-250.0, 3.0, 300.0]), offset, RULES) is None
    assert "out of the sagittal plane" in limits.workspace_violation(
        np.array([-250.0, 40.0, 300.0]), offset, RULES
    )
    assert "outside the line's box" in limits.workspace_violation(
        np.array([-250.0, 0.0, 600.0]), offset, RULES
    )


def test_speed_watch_flags_a_joint_over_its_limit():
    watch = limits.SpeedWatch(np.full(7, 0.04), factor=1.5)
    q = np.zeros(7)
    for k in range(30):
        assert watch.check(k * 0.01, q + k * 0.01 * 0.05) is None  # 0.05 rad/s < 1.5 x 0.04
    fast = None
    for k in range(30, 60):
        fast = fast or watch.check(k * 0.01, q + 0.015 + (k - 30) * 0.01 * 0.1)
    assert fast is not None and "A1" in fast
    assert watch.peak_share > 1.5  # its share of the 2.5 % limit itself


def test_force_watch_reports_every_excursion_with_its_phase_and_peak():
    watch = limits.ForceWatch(40.0)
    samples = [("lifting", 10.0), ("stopping", 63.4), ("stopping", 41.0), ("stopping", 20.0)]
    samples += [("lowering", 15.0), ("lowering", 81.7), ("lowering", 39.0)]
    overs = []
    for k, (phase, force) in enumerate(samples):
        watch.update(0.01 * k, phase, force)
        overs.append(watch.over)
    assert overs == [False, True, True, False, False, True, False]
    got = [(e.phase, e.peak_n, e.samples, round(e.t_end_s - e.t_start_s, 3)) for e in watch.excursions]
    assert got == [("stopping", 63.4, 2, 0.01), ("lowering", 81.7, 1, 0.0)]


def test_only_a_motion_against_the_force_pushes_into_it():
    down = np.array([0.0, 0.0, -50.0])  # an arm pressing down on the grasp
    assert not limits.pushes_into(down, np.array([0.0, 0.0, -1.0]))  # lowering yields to it
    assert limits.pushes_into(down, np.array([0.1, 0.0, 1.0]))  # lifting presses into it
