"""The robot's measured joints stay within the speed limit in every phase, the lowering included.

Under Cartesian impedance the host's commands move the spring's set point, and the arm and the
spring move the robot's joints: on 330/200 the set point runs up to 200 mm from the grasp to
carry the arm. Before the motion was paced by the measured joints, the forearm, propped on the
hand at the end of the lowering, slid down once the set point had run 50 mm below it, and the
robot's joints followed it at 1.6x the limit at this speed (3.6x at 2.5 %), with every command
within the limit. Judged on the recorded joint states over FRI's real UDP path, by sample count
and the robot's own stamps, never by the wall clock.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
from dummyarm.identify.path import MAX_SPEED_RAD_S
from dummyarm.robot import kinematics
from dummyarm.robot.kinematics import TcpTransform

from tests.support import joint_speed


def test_the_measured_joints_stay_within_the_limit_while_the_spring_carries_the_arm_and_lowers_it(tmp_path):
    out = tmp_path / "s"
    cmd = [sys.executable, "-m", "dummyarm.cli", "identify", "--twin", "--out", str(out), "--no-rrd"]
    run = subprocess.run(
        [*cmd, "--l1", "330", "--l2", "200", "--speed-fraction", "0.1"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    doc = json.loads((out / "identify.json").read_text())
    assert doc["stop"]["reason"] == "determined" and doc["lowered"], doc["stop"]
    rec = joint_speed.read(out)
    assert list(rec.phases_ns) == ["lifting", "stopping", "lowering", "rest"]
    # the session stored a deflection: the commanded pose far from the measured grasp at the stop
    # (the spring's stretch that carries the arm), which the lowering had to release
    tcp = TcpTransform()
    t_stop = rec.phases_ns["stopping"]
    q_meas = rec.joints_rad[np.searchsorted(rec.t_ns, t_stop)]
    q_cmd = rec.command_rad[np.searchsorted(rec.t_command_ns, t_stop) - 1]
    stretch = kinematics.tcp_pose(q_cmd, tcp)[:3, 3] - kinematics.tcp_pose(q_meas, tcp)[:3, 3]
    assert np.linalg.norm(stretch) > 0.1
    limit = doc["speed_fraction"] * np.asarray(MAX_SPEED_RAD_S)
    shares = joint_speed.speed_shares(rec.t_ns, rec.joints_rad, limit)
    lifting = (rec.t_ns >= rec.phases_ns["lifting"]) & (rec.t_ns < t_stop)
    after = rec.t_ns >= t_stop
    assert lifting.sum() > 500 and after.sum() > 500  # samples, not seconds
    peak_lifting, peak_after = float(np.max(shares[lifting])), float(np.max(shares[after]))
    assert peak_lifting < 1.0 and peak_after < 1.0, (peak_lifting, peak_after)
    # and the commands stayed within it too (the existing bound), the last one the grasp pose
    command_shares = joint_speed.speed_shares(rec.t_command_ns, rec.command_rad, limit)
    assert np.max(command_shares) <= 1.0
    assert np.max(np.abs(rec.command_rad[-1] - rec.command_rad[0])) < 1e-3
    # identify.json reports the same as the bag
    assert doc["peak_joint_speed_share_after_stop"] < 1.0 and doc["peak_joint_speed_share"] < 1.0


def test_the_paper_line_at_the_papers_speed_keeps_the_measured_joints_within_the_limit(tmp_path):
    """The README's command with the eq. 3 line: the hand crossing its wrist range took the joints
    to 1.49 x the limit in the lift and 2.0 x in the lowering before the wrist damper was raised
    from 0.30 N m s and the line's lowering braked (docs/identify.md, "The eq. 3 line's lowering")."""
    out = tmp_path / "s"
    cmd = [sys.executable, "-m", "dummyarm.cli", "identify", "--twin", "--out", str(out), "--no-rrd"]
    paper = [*cmd, "--motion", "paper", "--l1", "300", "--l2", "200"]
    run = subprocess.run(paper, capture_output=True, text=True, timeout=1800)
    assert run.returncode == 0, run.stderr[-2000:]
    doc = json.loads((out / "identify.json").read_text())
    assert doc["speed_fraction"] == 0.025 and doc["motion"]["kind"] == "paper" and doc["lowered"]
    rec = joint_speed.read(out)
    limit = doc["speed_fraction"] * np.asarray(MAX_SPEED_RAD_S)
    shares = joint_speed.speed_shares(rec.t_ns, rec.joints_rad, limit)
    t_stop = rec.phases_ns["stopping"]
    lifting = (rec.t_ns >= rec.phases_ns["lifting"]) & (rec.t_ns < t_stop)
    after = rec.t_ns >= t_stop
    assert lifting.sum() > 5000 and after.sum() > 5000  # the whole line and its lowering, in samples
    peak_lifting, peak_after = float(np.max(shares[lifting])), float(np.max(shares[after]))
    assert peak_lifting < 1.0 and peak_after < 1.0, (peak_lifting, peak_after)
    assert np.max(joint_speed.speed_shares(rec.t_command_ns, rec.command_rad, limit)) <= 1.0
