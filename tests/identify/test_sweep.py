"""`identify --3d`'s sweep (identify/sweep.py), kinematically: the commands it gives the robot.

The grasp pose turns about the vertical through the estimated shoulder, towards +y of S, each
joint increment within the speed limit, to the sweep's end; a stop then lowers along the whole
history, the sweep undone first. The twin runs of `identify --twin --3d` are in docs/method.md.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from dummyarm.errors import DummyarmError
from dummyarm.estimate.synthetic import PathSpec, synthetic_path_3d
from dummyarm.identify.active import RATE_SHARE, ActiveMotion
from dummyarm.identify.commander import LIFTING, LOWERING, REST
from dummyarm.identify.limits import StopRules
from dummyarm.identify.online import Snapshot
from dummyarm.identify.path import plan
from dummyarm.identify.sweep import SweepMotion, SweepState, check_sweep_deg
from dummyarm.robot import kinematics

from tests.support.snapshots import determined_snapshot

DT_S = 0.05  # a coarse FRI cycle keeps the test short; the bound is per cycle whatever its length
SHOULDER_S_MM = (-480.0, 90.0)  # the sagittal estimate's shoulder (the sweep turns about fit3d's)


@pytest.fixture(scope="module")
def line():
    from dummyarm import params as hw
    from dummyarm.twin.identify import SHOULDER_XY_M
    from dummyarm.twin.sim import Twin

    return plan(
        Twin(hw.load().with_lengths(300.0, 200.0), shoulder_xy_m=SHOULDER_XY_M).robot_q, grid_points=101
    )


def _determined_in_s() -> Snapshot:
    """The sagittal estimate the stop reads as determined: the sweep's cue."""
    return determined_snapshot(t_s=20.0, q1_deg=10.0, q2_deg=30.0, shoulder_xz_mm=SHOULDER_S_MM)


def test_the_sweep_turns_the_grasp_about_the_shoulders_vertical_within_the_speed_limit(line):
    rules = StopRules()
    # towards -y of S: in the twin's seat that is towards the robot (the other way its reach ends
    # the sweep at a few degrees from the resting grasp)
    # the synthetic arm's shoulder is a ball, not the dummy's chain: fit3d's ball model (a person's)
    motion = SweepMotion(ActiveMotion(line, rules), rules, sweep_deg=-6.0, subject="person")
    frame = motion.frame
    # the path so far, as the online 3D estimate holds it: a lift with a swing (its shoulder known)
    lifted, shoulder_mm = synthetic_path_3d(
        PathSpec(lift_end_deg=40.0, n_points=1000), yaw_end_deg=20.0, seed=3
    )
    for t, xyz, axis in zip(lifted.t_s, lifted.xyz_mm, lifted.forearm_axis, strict=True):
        motion.online.add(float(t), xyz, axis)
    assert motion.sweep_check(None) is None and not motion.sweeping  # nothing known: the lift goes on
    assert motion.sweep_check(_determined_in_s()) is None and motion.sweeping  # handed over, no stop
    held = motion.inner.cmd.copy()
    steps = 0
    while motion.state.pivot_m is None and steps < 100000:  # fit3d runs in its thread: the grasp holds
        q = motion.step(DT_S)
        if motion.state.pivot_m is None:
            assert np.array_equal(q, held)
        time.sleep(0.001)
        steps += 1
    # the sweep turns about the vertical through fit3d's shoulder
    fit = motion.online.latest()
    assert motion.state.pivot_s_mm == (fit.shoulder_x_mm, fit.shoulder_y_mm, fit.shoulder_z_mm)
    assert np.allclose(motion.state.pivot_s_mm, shoulder_mm, atol=15.0), (
        motion.state.pivot_s_mm,
        shoulder_mm,
    )
    pivot = motion.state.pivot_m
    start = kinematics.tcp_pose(motion.inner.cmd, motion.inner.tcp)
    radius0 = np.linalg.norm((start[:3, 3] - pivot) - ((start[:3, 3] - pivot) @ frame.z_hat) * frame.z_hat)
    prev, reason, steps = motion.inner.cmd.copy(), None, 0
    while reason is None and steps < 4000:
        now = motion.step(DT_S)
        assert np.all(np.abs(now - prev) <= motion.inner.limit * DT_S * RATE_SHARE + 1e-12)
        pose = kinematics.tcp_pose(now, motion.inner.tcp)
        rel = pose[:3, 3] - pivot
        height = rel @ frame.z_hat
        radius = np.linalg.norm(rel - height * frame.z_hat)
        # on the circle about the pivot's vertical (the IK leaves at most 1 mm per cycle to the next)
        assert abs(radius - radius0) < 2e-3 and abs(height - (start[:3, 3] - pivot) @ frame.z_hat) < 2e-3
        assert (pose[:3, 3] - frame.origin_m) @ frame.rotation[1] <= 1e-3  # towards -y of S only
        prev, steps = now, steps + 1
        reason = motion.sweep_check(_determined_in_s())
    # fit3d's l_h1 and shoulder allow for the dummy's offset axes over the 20 deg swing (24 mm):
    # not determined, so the sweep runs to its end
    assert reason is not None and reason[0] == "sweep_end", reason
    assert math.degrees(motion.state.angle_rad) == pytest.approx(6.0, abs=0.05)
    assert motion.phase == LIFTING
    end = kinematics.tcp_pose(motion.inner.cmd, motion.inner.tcp)
    a, b = (v - (v @ frame.z_hat) * frame.z_hat for v in (start[:3, 0], end[:3, 0]))  # horizontal
    turned = math.degrees(math.atan2(np.cross(a, b) @ frame.z_hat, a @ b))
    assert turned == pytest.approx(-6.0, abs=0.2)  # the gripper turns with the arm, not only moves
    motion.stop(*reason)
    lowered = False
    while not motion.done and steps < 40000:
        now = motion.step(DT_S)
        assert np.all(np.abs(now - prev) <= motion.inner.limit * DT_S * RATE_SHARE + 1e-12)
        lowered |= motion.phase == LOWERING
        prev, steps = now, steps + 1
    assert lowered and motion.phase == REST
    assert np.allclose(motion.inner.cmd, line.joints_rad[0], atol=1e-12)  # back at the grasp pose
    assert motion.summary()["sweep"]["commanded_deg"] == pytest.approx(-6.0, abs=0.05)


@pytest.mark.parametrize("bad", [0.0, -31.0, 31.0, float("nan")])
def test_a_sweep_outside_its_range_is_a_one_line_error(bad):
    with pytest.raises(DummyarmError, match="--sweep-deg must be within"):
        check_sweep_deg(bad)


def test_the_sweep_waits_while_the_robots_measured_joints_run_fast(line):
    """The measured joints pace the sweep as they pace the lift: under impedance the spring and the
    arm move them, so a sweep whose commands keep within the limit may still run them past it."""
    rules = StopRules()
    motion = SweepMotion(ActiveMotion(line, rules), rules, sweep_deg=-6.0)
    inner, frame = motion.inner, motion.frame
    pivot = frame.origin_m + (SHOULDER_S_MM[0] * frame.x_hat + SHOULDER_S_MM[1] * frame.z_hat) * 1e-3
    motion.state = SweepState(
        started_s=0.0, pivot_m=pivot, base_pose=kinematics.tcp_pose(inner.cmd, inner.tcp)
    )

    def sweep_for(seconds: float, measured_share: float) -> float:
        """Degrees swept in `seconds` while the measured A1 runs at `measured_share` of its limit."""
        start, q_measured = motion.state.angle_rad, inner.cmd.copy()
        for _ in range(round(seconds / DT_S)):
            q_measured[0] += measured_share * inner.limit[0] * DT_S
            inner.measured_speed.add(inner.t_s, q_measured.copy())
            motion.step(DT_S)
        return math.degrees(motion.state.angle_rad - start)

    assert sweep_for(3.0, 0.0) > 0.5  # quiet joints: the sweep ramps in and turns
    quiet_deg = sweep_for(1.0, 0.0)
    assert sweep_for(1.0, 0.95) < 0.5 * quiet_deg  # running near the limit: it slows within SLOW_S...
    assert sweep_for(3.0, 0.95) == pytest.approx(0.0, abs=1e-9)  # ...and holds while they run
    assert sweep_for(20.0, 0.0) > quiet_deg  # quiet again: it goes on
