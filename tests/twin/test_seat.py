"""The twin's seat for `identify --twin` (twin/seat.py): every paper size at abduction 0, 20 and 40
deg is seated where the LBR reaches the lift and `--3d`'s sweep, and the seat holds once the twin
has laid the arm down and grasped it (the host's own line plan from the twin's grasp, and the sweep
solved from there). Kinematic only: no twin run.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from dummyarm import params as hw
from dummyarm.errors import DummyarmError
from dummyarm.identify.path import plan
from dummyarm.identify.sweep import SWEEP_DEG
from dummyarm.robot.kinematics import JOINT_LIMITS_RAD
from dummyarm.twin import mjcf, seat
from dummyarm.twin.sim import Twin

SIZES = [(l1, l2) for l1 in (270.0, 300.0, 330.0) for l2 in (180.0, 200.0)]
ABDUCTIONS_DEG = (0.0, 20.0, 40.0)


def _seated_twin(params: hw.HardwareParams, abduction_deg: float, s: seat.Seat) -> Twin:
    return Twin(
        params,
        shoulder_xy_m=s.shoulder_xy_m,
        abduction_rad=math.radians(abduction_deg),
        heading_rad=s.heading_rad,
        ik_seed_rad=s.robot_q_rad,
    )


@pytest.mark.parametrize("abduction_deg", ABDUCTIONS_DEG)
@pytest.mark.parametrize(("l1", "l2"), SIZES)
def test_every_paper_size_and_abduction_is_seated_where_the_robot_reaches_the_lift_and_the_sweep(
    l1: float, l2: float, abduction_deg: float
) -> None:
    params = hw.load().with_lengths(l1, l2)
    s = seat.find_seat(params, math.radians(abduction_deg), 0.0, SWEEP_DEG)
    assert s.margin_deg >= seat.MARGIN_DEG
    twin = _seated_twin(params, abduction_deg, s)  # settles the arm and grasps it: raises if unreachable
    # the seat's place is where the twin put the shoulder (not a fallback of its own)
    assert np.allclose(twin.layout.shoulder_pos_m[:2], s.shoulder_xy_m)
    # the host's eq. 3 line from the twin's grasp: planned (not refused), every joint inside its limits
    line = plan(twin.robot_q, grid_points=101)
    line_margin = float(np.degrees(np.min(JOINT_LIMITS_RAD - np.abs(line.joints_rad))))
    assert line_margin >= seat.MARGIN_DEG - 2.0  # the settled arm lies within a few mm of the check's
    # the lift and the sweep from the seat, re-checked with the twin's grasp posture
    m = seat.turned(seat.motion(params, math.radians(abduction_deg), 0.0, SWEEP_DEG), s.heading_rad)
    margin, where, _ = seat.check(m, s.shoulder_xy_m, twin.robot_q)
    assert margin >= seat.MARGIN_DEG - 2.0, where


def test_the_usual_seat_cannot_carry_the_abducted_arms_sweep_and_the_seat_moves() -> None:
    """The check can fail: at 40 deg from the usual seat the ring (or the line) is out of reach."""
    params = hw.load().with_lengths(300.0, 200.0)
    m = seat.motion(params, math.radians(40.0), 0.0, SWEEP_DEG)
    margin, _, _ = seat.check(m, mjcf.IDENTIFY_SHOULDER_XY_M, seat.IK_SEED_RAD)
    assert margin < seat.MARGIN_DEG
    assert seat.find_seat(params, math.radians(40.0), 0.0, SWEEP_DEG).moved


def test_the_sweep_is_checked_on_its_side_and_angle() -> None:
    """The same seat, asked a sweep: the check follows the sweep's poses (a larger one costs margin)."""
    params = hw.load().with_lengths(300.0, 200.0)
    s = seat.find_seat(params, 0.0, 0.0, SWEEP_DEG)
    m_none = seat.turned(seat.motion(params, 0.0, 0.0, None), s.heading_rad)
    m_sweep = seat.turned(seat.motion(params, 0.0, 0.0, SWEEP_DEG), s.heading_rad)
    assert m_none.sweep_rad == 0.0 and m_sweep.sweep_rad == pytest.approx(math.radians(SWEEP_DEG))
    without, _, _ = seat.check(m_none, s.shoulder_xy_m, s.robot_q_rad)
    with_sweep, _, _ = seat.check(m_sweep, s.shoulder_xy_m, s.robot_q_rad)
    assert with_sweep <= without


def test_no_seat_is_one_line_before_anything_moves(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(seat, "MARGIN_DEG", 60.0)  # a margin no place gives
    with pytest.raises(DummyarmError) as e:
        seat.find_seat(hw.load().with_lengths(300.0, 200.0), math.radians(40.0), 0.0, SWEEP_DEG)
    assert "\n" not in str(e.value) and "no seat" in str(e.value) and "40 deg" in str(e.value)


def test_a_chosen_turn_is_kept_and_only_the_place_is_searched() -> None:
    """--seat-turn-deg: the subject stays turned as asked (the roll of issue #20 was measured at
    +30 deg); the place is wherever the robot reaches the motion with the margin."""
    params = hw.load().with_lengths(300.0, 200.0)
    s = seat.find_seat(params, 0.0, 0.0, SWEEP_DEG, heading_rad=math.radians(30.0))
    assert s.heading_rad == pytest.approx(math.radians(30.0)) and s.moved
    assert s.margin_deg >= seat.MARGIN_DEG
    m = seat.turned(seat.motion(params, 0.0, 0.0, SWEEP_DEG), s.heading_rad)
    assert seat.check(m, s.shoulder_xy_m, s.robot_q_rad)[0] >= seat.MARGIN_DEG


def test_a_turn_the_robot_cannot_work_at_is_refused_in_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(seat, "MARGIN_DEG", 60.0)
    with pytest.raises(DummyarmError) as e:
        seat.find_seat(
            hw.load().with_lengths(300.0, 200.0), 0.0, 0.0, SWEEP_DEG, heading_rad=math.radians(30.0)
        )
    assert "\n" not in str(e.value) and "no seat" in str(e.value) and "--seat-turn-deg" in str(e.value)
