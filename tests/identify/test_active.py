"""The active motion's parts: phase A's resting-elbow fit, the statics, the planner's choice, the lowering."""

from __future__ import annotations

import math

import numpy as np
import pytest
from dummyarm.identify import planner
from dummyarm.identify.active import RATE_SHARE, ActiveMotion
from dummyarm.identify.commander import LOWERING, REST
from dummyarm.identify.limits import StopRules
from dummyarm.identify.path import plan

G = 9.81


def test_the_force_budget_stays_below_the_robot_applications_spring_limit():
    from dummyarm.identify.active import FORCE_BUDGET_N
    from dummyarm.robot.lbr_application import MAX_FORCE_N

    assert min(MAX_FORCE_N[0], MAX_FORCE_N[2]) > FORCE_BUDGET_N  # x and z: the sagittal plane
    assert ActiveMotion.force_budget(StopRules(max_force_n=20.0)) == 18.0


def test_the_resting_elbow_fit_finds_l2_and_waits_for_ten_degrees_of_turn():
    rng = np.random.default_rng(1)
    elbow, l2 = np.array([-200.0, 3.0]), 187.0
    fit = planner.RestingElbowFit(slip_mm=2.5)
    for psi in np.radians(np.linspace(-10.0, 9.0, 400)):
        grasp = elbow + l2 * np.array([math.cos(psi), math.sin(psi)]) + rng.normal(0.0, 0.2, 2)
        fit.add(grasp, float(psi))
        if math.degrees(fit.psi_hi - fit.psi_lo) < planner.RestingElbowFit.MIN_TURN_DEG:
            assert fit.solve() is None
    found_elbow, found_l2, half = fit.solve()
    assert abs(found_l2 - l2) < 1.0 and np.linalg.norm(found_elbow - elbow) < 1.0
    assert 2.5 < half < 5.0  # the slip budget is part of the half-width


def test_the_static_force_balances_both_joints_of_a_two_link_arm():
    """f = J_h^-T g_h (eq. 2, tau_h = 0), checked against the torques of point masses."""
    l1, l2, m1, c1, m2, c2 = 0.30, 0.20, 1.55, 0.14, 1.32, 0.26
    # the fit's sums as two samples at cos = 1 would leave them
    gravity = planner.GravityFit(
        g2_num=2.0 * G * m2 * c2 / l2, g2_den=2.0, g1_num=2.0 * G * (m1 * c1 / l1 + m2), g1_den=2.0
    )
    for q1, q2 in [(0.0, 0.5), (0.3, 1.2), (-0.15, 0.3), (0.6, 1.9)]:
        f = gravity.force(q1, q2)
        u1 = np.array([math.cos(q1), math.sin(q1)])
        u2 = np.array([math.cos(q1 + q2), math.sin(q1 + q2)])
        grasp, elbow = l1 * u1 + l2 * u2, l1 * u1
        shoulder_torque = grasp[0] * f[1] - grasp[1] * f[0]
        elbow_torque = (grasp - elbow)[0] * f[1] - (grasp - elbow)[1] * f[0]
        # the weights' torques about each joint (positive: flexing)
        need_shoulder = G * (m1 * c1 * u1[0] + m2 * (elbow[0] + c2 * u2[0]))
        need_elbow = G * m2 * c2 * u2[0]
        assert shoulder_torque == pytest.approx(need_shoulder, rel=1e-9)
        assert elbow_torque == pytest.approx(need_elbow, rel=1e-9)


def _limits(**kw: object) -> planner.Limits:
    base = {
        "q1_range_deg": (-10.0, 180.0),
        "q2_range_deg": (0.0, 145.0),
        "box_x_mm": (-540.0, 30.0),
        "box_z_mm": (-30.0, 540.0),
        "force_budget_n": 26.0,
    }
    return planner.Limits(**{**base, **kw})


def _gravity() -> planner.GravityFit:
    return planner.GravityFit(g2_num=12.0, g2_den=2.0, g1_num=40.0, g1_den=2.0)


def test_the_planner_lifts_the_humerus_and_stays_inside_the_ranges_and_the_box():
    model = planner.ArmModel(np.array([-500.0, 90.0]), 300.0, 200.0)
    choice = planner.choose(model, _gravity(), math.radians(-8.0), math.radians(40.0), _limits())
    assert choice is not None and choice.why == "information" and choice.dq_unit[0] > 0.0
    # near the elbow's upper end no stretch may flex it further
    q2_top = math.radians(145.0 - planner.RANGE_MARGIN_DEG - 1.0)
    choice = planner.choose(model, _gravity(), 0.2, q2_top, _limits())
    assert choice is not None and choice.dq_unit[1] <= 0.2
    # a box that ends just above the grasp leaves no stretch at all
    q1, q2 = math.radians(-8.0), math.radians(40.0)
    z = model.grasp(q1, q2)[1]
    assert planner.choose(model, _gravity(), q1, q2, _limits(box_z_mm=(-30.0, z + 1.0))) is None


def test_a_lift_whose_pull_needs_the_set_point_outside_the_applications_workspace_is_not_chosen():
    """The set point leads the grasp by the pull / K: with the forearm turned little, lifting the
    humerus needs a large pull along the extended arm, outwards, which the robot application's
    box bounds (lbr_application.WORKSPACE_X_MM); the planner then turns the forearm instead."""
    model = planner.ArmModel(np.array([-530.0, 90.0]), 330.0, 200.0)
    q1, q2 = math.radians(-8.0), math.radians(20.0)
    open_box = planner.choose(model, _gravity(), q1, q2, _limits(force_budget_n=60.0))
    assert open_box is not None and open_box.why == "information"
    force = _gravity().force(q1 + math.radians(3.0), q2)
    grasp_x = model.grasp(q1, q2)[0]
    assert force[0] > 10.0  # outwards along the forearm: tension
    tight = _limits(force_budget_n=60.0, setpoint_x_mm=(-600.0, grasp_x + 0.5 * force[0] / 0.1))
    choice = planner.choose(model, _gravity(), q1, q2, tight)
    assert choice is not None and choice.why == "force" and choice.dq_unit[0] < 1e-6
    assert not planner.can_lift(model, _gravity(), q1, q2, tight)
    assert planner.can_lift(model, _gravity(), q1, q2, _limits(force_budget_n=60.0))


def test_the_twin_applies_the_robot_applications_workspace_about_the_grasp():
    from dummyarm.robot import lbr_application as app
    from dummyarm.twin.setpoint import application_workspace_m

    grasp = np.array([-0.45, -0.60, 0.06])
    # the twin's grasp frame: x along the forearm towards the hand (world -x), z down into it
    rotation = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
    lo, hi = application_workspace_m(grasp, rotation)
    # S's x (the forearm) is world -x: the outward face is towards -x
    assert lo[0] == pytest.approx(grasp[0] - app.WORKSPACE_X_MM[1] * 1e-3)
    assert hi[0] == pytest.approx(grasp[0] - app.WORKSPACE_X_MM[0] * 1e-3)
    assert lo[2] == pytest.approx(grasp[2] + app.WORKSPACE_Z_MM[0] * 1e-3)
    assert hi[2] == pytest.approx(grasp[2] + app.WORKSPACE_Z_MM[1] * 1e-3)
    assert hi[1] - lo[1] == pytest.approx(2 * app.WORKSPACE_Y_MM * 1e-3)
    tilted = rotation @ np.array(
        [[math.cos(0.3), 0.0, math.sin(0.3)], [0.0, 1.0, 0.0], [-math.sin(0.3), 0.0, math.cos(0.3)]]
    )
    lo_t, hi_t = application_workspace_m(grasp, tilted)  # a forearm sloping down: the same box
    assert np.allclose(lo_t, lo) and np.allclose(hi_t, hi)
    skew = np.array(
        [[math.cos(0.5), -math.sin(0.5), 0.0], [math.sin(0.5), math.cos(0.5), 0.0], [0.0, 0.0, 1.0]]
    )
    with pytest.raises(ValueError, match="world's x axis"):
        application_workspace_m(grasp, skew)


def test_the_sunrise_application_holds_the_same_workspace():
    import re
    from pathlib import Path

    from dummyarm.robot import lbr_application as app

    java = Path(__file__).resolve().parents[2] / "robot" / "sunrise" / "src" / "dummyarm"
    source = (java / "DummyarmIdentification.java").read_text(encoding="utf-8")

    def constant(name: str) -> tuple[float, ...]:
        match = re.search(rf"static final double(?:\[\])? {name} = ([^;]+);", source)
        assert match, name
        return tuple(float(v) for v in match.group(1).strip("{} ").split(","))

    assert constant("WORKSPACE_X_MM") == app.WORKSPACE_X_MM
    assert constant("WORKSPACE_Z_MM") == app.WORKSPACE_Z_MM
    assert constant("WORKSPACE_Y_MM") == (app.WORKSPACE_Y_MM,)
    assert constant("WORKSPACE_Y_SWEEP_MM") == (app.WORKSPACE_Y_SWEEP_MM,)  # identify --3d
    # the sweep's bound only where the operator's process data asks for it; the sagittal one else
    assert '"dummyarmSweep3d"' in source
    assert "Boolean.TRUE.equals(sweep) ? WORKSPACE_Y_SWEEP_MM : WORKSPACE_Y_MM" in source
    assert "watchLimits(hold, grasp, rest, workspaceYMm)" in source
    check = source[source.index("static String outsideWorkspace") :]
    for name in (
        "WORKSPACE_X_MM[0]",
        "WORKSPACE_X_MM[1]",
        "WORKSPACE_Z_MM[0]",
        "WORKSPACE_Z_MM[1]",
        "Math.abs(y) > workspaceYMm",
    ):
        assert name in check
    assert "outsideWorkspace(rest, lbr.getCommandedCartesianPosition(grasp), workspaceYMm)" in source
    assert "hold.cancel()" in source[source.index("String outside") :]


@pytest.fixture(scope="module")
def line():
    from dummyarm import params as hw
    from dummyarm.twin.identify import SHOULDER_XY_M
    from dummyarm.twin.sim import Twin

    return plan(
        Twin(hw.load().with_lengths(300.0, 200.0), shoulder_xy_m=SHOULDER_XY_M).robot_q, grid_points=101
    )


def test_a_stop_brakes_then_lowers_back_to_the_grasp_pose_within_the_speed_limit(line):
    motion = ActiveMotion(line, StopRules())
    rng = np.random.default_rng(0)
    q = motion.cmd.copy()
    for _ in range(300):  # a wandering commanded path stands in for the lift's
        q = q + rng.uniform(-1.0, 1.0, 7) * motion.limit * 0.01 * 0.5
        motion._advance(q, 0.01)
    motion.stop("operator", "test")
    steps, prev, lowered = 0, motion.cmd.copy(), False
    while not motion.done and steps < 5000:
        now = motion.step(0.01)
        assert np.all(np.abs(now - prev) <= motion.limit * 0.01 * RATE_SHARE + 1e-12)
        lowered |= motion.phase == LOWERING
        prev, steps = now, steps + 1
    assert lowered and motion.phase == REST
    assert np.allclose(motion.cmd, line.joints_rad[0], atol=1e-12)
    assert motion.stopped.reason == "operator"


def _held_still(l1: float, l2: float):
    """The active motion on the twin's grasp posture for l1/l2 with an arm that never moves: the
    spring's pull (100 N/m of the set point's lead) is all the robot measures."""
    from dummyarm import params as hw
    from dummyarm.robot import kinematics
    from dummyarm.robot.stream import RobotSample
    from dummyarm.twin.identify import SHOULDER_XY_M
    from dummyarm.twin.sim import Twin

    params = hw.load().with_lengths(l1, l2)
    q0 = Twin(params, shoulder_xy_m=SHOULDER_XY_M).robot_q
    motion = ActiveMotion(plan(q0, grid_points=101), StopRules.for_arm(params))
    position, quat = kinematics.pose_to_position_quaternion(kinematics.tcp_pose(q0, motion.tcp))
    for _ in range(3000):
        pull = 0.1 * np.linalg.norm(motion.setpoint[:2])  # 100 N/m of the set point's lead (mm)
        motion.observe(RobotSample(0, 0, position, quat, q0.copy()), None, np.array([0.0, 0.0, -pull]))
        motion.step(0.01)
        # never closer to stretched than the start, nor than 3 deg
        assert abs(motion.cmd[3]) >= min(abs(q0[3]), math.radians(3.0)) - 1e-9
        if motion.stopped:
            break
    return motion


def test_a_grasp_at_the_end_of_the_robots_reach_is_a_stop_that_names_the_robot():
    """The bench's seeded arm 326/217: the grasp 772 mm from the LBR's base axis, its elbow A4
    2.6 deg from stretched. The lead that would lift the forearm needs a set point out of reach;
    the command used to stretch A4 to 0 (a posture the IK never left) and, minutes later, the arm
    not having moved, the stop blamed the person. Here the arm does not move (it is too heavy for
    the spring's first pull there: 3 N), as on the twin."""
    motion = _held_still(325.7, 217.1)
    assert motion.stopped is not None and motion.stopped.reason == "workspace", motion.stopped
    assert "out of the robot's reach" in motion.stopped.detail
    assert "place the robot closer to the dummy" in motion.stopped.detail
    assert "person" not in motion.stopped.detail
    assert motion.t_s < 15.0  # seconds of robot time, not the two minutes it crept before


def test_an_arm_held_against_the_full_pull_is_a_stop_on_force_that_names_the_person():
    # within reach (300/200: A4 29 deg from stretched), the lead grows to the budget's pull; the
    # set point may run out of reach doing so (the bench's resisting patient on 292/176 did),
    # which must not make it the robot's fault
    motion = _held_still(300.0, 200.0)
    assert motion.stopped is not None and motion.stopped.reason == "force", motion.stopped
    assert "the person resists" in motion.stopped.detail
