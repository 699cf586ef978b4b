"""The host's motion: IK against FK, the eq. 3 line in joint space, the commander's speed and lowering."""

from __future__ import annotations

import numpy as np
import pytest
from dummyarm.errors import DummyarmError
from dummyarm.identify import ik
from dummyarm.identify import path as lift
from dummyarm.identify.commander import LOWERING, RAMP_S, REST, Commander
from dummyarm.robot import kinematics
from dummyarm.robot.lbr_application import x_r_offset_m
from scipy.spatial.transform import Rotation

# A grasp posture from which the LBR reaches the whole line (the twin's identify placement, 300/200).
GRASP_Q = np.radians([-99.0, 40.0, 10.0, -102.0, 12.0, 36.0, -99.0])


@pytest.fixture(scope="module")
def grasp_q():
    from dummyarm import params as hw
    from dummyarm.twin.identify import SHOULDER_XY_M
    from dummyarm.twin.sim import Twin

    return Twin(hw.load().with_lengths(300.0, 200.0), shoulder_xy_m=SHOULDER_XY_M).robot_q


@pytest.fixture(scope="module")
def line(grasp_q):
    return lift.plan(grasp_q, grid_points=101)


def test_ik_reaches_poses_that_fk_made_and_keeps_the_posture():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q_true = GRASP_Q + rng.uniform(-0.3, 0.3, 7)
        target = kinematics.tcp_pose(q_true)
        q = ik.solve(target, GRASP_Q, GRASP_Q)
        err = ik.pose_error(kinematics.tcp_pose(q), target)
        assert np.max(np.abs(err)) < 1e-6
    # the same pose from the posture itself: the null-space term leaves the posture alone
    q = ik.solve(kinematics.tcp_pose(GRASP_Q), GRASP_Q, GRASP_Q)
    assert np.allclose(q, GRASP_Q, atol=1e-9)


def test_ik_refuses_an_unreachable_pose_with_a_clear_error():
    target = kinematics.tcp_pose(GRASP_Q)
    target[:3, 3] = [2.0, 0.0, 0.5]  # beyond the 0.8 m arm
    with pytest.raises(DummyarmError, match="cannot reach"):
        ik.solve(target, GRASP_Q, GRASP_Q)


def test_joint_line_is_eq3_in_the_sagittal_plane(grasp_q, line):
    start = kinematics.tcp_pose(grasp_q)
    dx, dz, dpsi = x_r_offset_m()
    frame = line.frame
    for s, q in zip(line.s, line.joints_rad, strict=True):
        pose = kinematics.tcp_pose(q)
        d = pose[:3, 3] - start[:3, 3]
        # towards the elbow (-x of S) and up, l_h0 (cos q_hf + 1), l_h0 (sin q_hf + 1) at the end
        assert np.allclose(frame.rotation @ d, s * np.array([-dx, 0.0, dz]), atol=1e-6)
        turn = Rotation.from_matrix(pose[:3, :3] @ start[:3, :3].T).as_rotvec()
        assert np.allclose(turn, s * dpsi * np.cross(frame.x_hat, frame.z_hat), atol=1e-6)
    assert np.all(np.abs(line.joints_rad) < kinematics.JOINT_LIMITS_RAD - ik.JOINT_LIMIT_MARGIN_RAD)


def test_commander_keeps_every_joint_within_its_limit_and_lowers_along_the_line(line):
    cmd = Commander(line)
    dt = 0.01
    previous = cmd.step(dt)
    peak = 0.0
    for _ in range(int(3.0 / dt)):  # lift for 3 s
        q = cmd.step(dt)
        peak = max(peak, float(np.max(np.abs(q - previous) / dt / line.speed_limit_rad_s)))
        previous = q
    s_stop = cmd.s
    cmd.stop("operator")
    seen_lowering = False
    while not cmd.done:
        q = cmd.step(dt)
        peak = max(peak, float(np.max(np.abs(q - previous) / dt / line.speed_limit_rad_s)))
        previous = q
        seen_lowering |= cmd.phase == LOWERING
        assert cmd.s <= s_stop + 0.01  # braking goes on a little, never far
    assert seen_lowering and cmd.phase == REST
    assert peak <= 1.0 + 1e-6  # joint speed never above 2.5 % of its maximum
    assert np.allclose(q, line.joints_rad[0])  # back at the grasp
    assert cmd.stopped.reason == "operator"


def test_the_line_end_is_a_stop(line):
    cmd = Commander(line)
    while not cmd.done:
        cmd.step(0.05)
    assert cmd.stopped.reason == "line_end" and cmd.s_max == pytest.approx(1.0, abs=1e-3)


def test_a_held_lowering_brakes_to_rest_where_it_is_and_resumes_when_cleared(line):
    cmd = Commander(line)
    for _ in range(300):  # lift for 3 s
        cmd.step(0.01)
    cmd.stop("determined")
    while cmd.phase != LOWERING or cmd.rate > -0.5 * cmd.rate_max:
        cmd.step(0.01)  # brake, then lower at speed
    cmd.held = True
    s_held = cmd.s
    for _ in range(300):
        cmd.step(0.01)
    assert cmd.rate == 0.0 and cmd.phase == LOWERING
    assert s_held - cmd.s < 0.5 * cmd.rate_max * RAMP_S  # at most the braking ramp, then still
    s_still = cmd.s
    cmd.step(0.01)
    assert cmd.s == s_still
    cmd.held = False
    while not cmd.done:
        cmd.step(0.01)
    assert cmd.s == 0.0 and cmd.stopped.reason == "determined"


def test_the_line_is_paced_by_the_measured_joints_and_goes_on_once_they_slow(line):
    """Under Cartesian impedance the arm and the spring move the robot's joints: the commander
    stops moving its set point on while the measured joints run at 0.8 x the limit or more."""
    from dummyarm.identify.safety import GOVERN_STOP
    from dummyarm.robot.stream import RobotSample

    cmd = Commander(line)
    dt, t_ns, q_meas = 0.01, 0, line.joints_rad[0].copy()
    fast = GOVERN_STOP * line.speed_limit_rad_s * dt  # per step: at GOVERN_STOP x the limit

    def sample(moving: bool) -> None:
        nonlocal t_ns, q_meas
        t_ns += int(dt * 1e9)
        q_meas = q_meas + (fast if moving else 0.0)
        cmd.observe(RobotSample(t_ns, t_ns, np.zeros(3), np.array([1.0, 0, 0, 0]), q_meas), None, np.zeros(3))

    for _ in range(300):  # lift at the full rate, the robot's joints still
        sample(False)
        cmd.step(dt)
    assert cmd.rate == pytest.approx(cmd.rate_max)
    for _ in range(40):  # the arm runs: within 0.2 s plus the 0.1 s window the line stands
        sample(True)
        cmd.step(dt)
    assert cmd.rate == 0.0 and cmd.phase != REST
    s_held = cmd.s
    for _ in range(100):
        sample(True)
        cmd.step(dt)
    assert cmd.s == s_held
    for _ in range(200):  # the arm at rest again: the line goes on, ramping up
        sample(False)
        cmd.step(dt)
    assert cmd.s > s_held and cmd.rate == pytest.approx(cmd.rate_max)


def test_the_lowering_takes_its_command_back_up_the_line_while_the_arm_runs_on_down(line):
    """330/200 on the eq. 3 line at 2.5 %: the forearm slid off its propped hand in the lowering
    and took the robot's joints to 2.2 x the limit with the set point standing still. Past the
    pace's stop the command goes back up the line (the spring takes up the arm), then lowers on."""
    from dummyarm.identify.safety import LOWER_GOVERN_STOP, REVERSE_SHARE
    from dummyarm.robot.stream import RobotSample

    cmd = Commander(line)
    dt, t_ns, q_meas = 0.01, 0, line.joints_rad[0].copy()
    share = 0.5 * (LOWER_GOVERN_STOP + 1.0)  # the measured joints at 0.8 x the limit: half the brake

    def sample(moving: bool, force_n: float = 10.0) -> None:
        nonlocal t_ns, q_meas
        t_ns += int(dt * 1e9)
        q_meas = q_meas - (share * line.speed_limit_rad_s * dt if moving else 0.0)
        quat = np.array([1.0, 0, 0, 0])
        cmd.observe(RobotSample(t_ns, t_ns, np.zeros(3), quat, q_meas), None, np.array([0.0, 0.0, force_n]))

    for _ in range(500):
        sample(False)
        cmd.step(dt)
    cmd.stop("determined")
    while cmd.phase != LOWERING or cmd.rate > -0.9 * cmd.rate_max:
        sample(False)
        cmd.step(dt)
    s_fall = cmd.s
    for _ in range(50):  # the arm falls
        sample(True)
        cmd.step(dt)
    assert cmd.rate == pytest.approx(0.5 * REVERSE_SHARE * cmd.rate_max, rel=0.05)
    assert cmd.s > s_fall - cmd.rate_max * 0.3  # the lowering turned within the window and SLOW_S
    s_up = cmd.s
    for _ in range(50):
        sample(True)
        cmd.step(dt)
    assert cmd.s > s_up and cmd.phase == LOWERING
    while not cmd.done:  # the arm still again: lowered to rest
        sample(False)
        cmd.step(dt)
    assert cmd.s == 0.0


def test_the_lowering_creeps_while_the_spring_lets_go_of_the_arm_fast(line):
    from dummyarm.identify.safety import SUPPORT_CREEP
    from dummyarm.robot.stream import RobotSample

    cmd = Commander(line)
    dt, t_ns, force_n = 0.01, 0, 20.0
    q = line.joints_rad[0]

    def sample(decline_n_s: float) -> None:
        nonlocal t_ns, force_n
        t_ns += int(dt * 1e9)
        force_n -= decline_n_s * dt
        cmd.observe(
            RobotSample(t_ns, t_ns, np.zeros(3), np.array([1.0, 0, 0, 0]), q), None, np.array([force_n, 0, 0])
        )
        cmd.step(dt)

    for _ in range(500):
        sample(0.0)
    cmd.stop("determined")
    while cmd.phase != LOWERING or cmd.rate > -0.99 * cmd.rate_max:
        sample(0.0)
    for _ in range(100):  # the grasp force falls 4 N/s, twice the decline the lowering slows from
        sample(4.0)
    assert cmd.rate == pytest.approx(-SUPPORT_CREEP * cmd.rate_max)
    for _ in range(200):  # the spring holds the arm again: the lowering speeds up
        sample(0.0)
    assert cmd.rate == pytest.approx(-cmd.rate_max)
