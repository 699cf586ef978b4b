"""The Sunrise application in robot/sunrise/ (which cannot be compiled here) uses the host's numbers.

Both sources are read as text: the Java constants are parsed and compared with
dummyarm.robot.lbr_application, and each constant must reach the API call that applies it, so a
value declared but never used fails too.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from dummyarm.robot import lbr_application as app
from dummyarm.twin import lbr
from dummyarm.twin.setpoint import ImpedanceConfig

SUNRISE = Path(__file__).resolve().parents[2] / "robot" / "sunrise"
JAVA = SUNRISE / "src" / "dummyarm" / "DummyarmIdentification.java"


@pytest.fixture(scope="module")
def source() -> str:
    return JAVA.read_text(encoding="utf-8")


def _constant(source: str, name: str) -> float | tuple[float, ...]:
    match = re.search(rf"static final (?:int|long|double|double\[\]) {name} = ([^;]+);", source)
    assert match, f"{name} is not declared in {JAVA.name}"
    text = match.group(1).strip()
    if text.startswith("{"):
        return tuple(float(v) for v in text.strip("{}").split(","))
    return float(text)


def test_fri_session_parameters(source):
    assert _constant(source, "FRI_PORT") == app.FRI_PORT == 30200
    assert _constant(source, "SEND_PERIOD_MS") == app.SEND_PERIOD_MS
    assert "config.setPortOnRemote(FRI_PORT)" in source
    assert "config.setSendPeriodMilliSec(SEND_PERIOD_MS)" in source
    assert "new FRIJointOverlay(session, ClientCommandMode.POSITION)" in source
    assert ".addMotionOverlay(overlay)" in source


def test_impedance_parameters(source):
    assert _constant(source, "STIFFNESS_XYZ_N_M") == app.STIFFNESS_N_M
    # KUKA's A, B, C turn about z, y, x; the host lists rotations about x, y, z
    assert _constant(source, "STIFFNESS_ABC_NM_RAD") == app.STIFFNESS_NM_RAD[::-1]
    assert _constant(source, "DAMPING_RATIO") == app.DAMPING_RATIO
    assert 0.1 <= app.DAMPING_RATIO <= 1.0  # the range KUKA's setDamping accepts
    assert _constant(source, "MAX_FORCE_XYZ_N") == app.MAX_FORCE_N
    assert _constant(source, "MAX_TORQUE_ABC_NM") == app.MAX_TORQUE_NM[::-1]
    assert _constant(source, "NULL_SPACE_STIFFNESS_NM_RAD") == app.NULL_SPACE_STIFFNESS_NM_RAD
    for axis, (array, i) in {
        "X": ("STIFFNESS_XYZ_N_M", 0),
        "Y": ("STIFFNESS_XYZ_N_M", 1),
        "Z": ("STIFFNESS_XYZ_N_M", 2),
        "A": ("STIFFNESS_ABC_NM_RAD", 0),
        "B": ("STIFFNESS_ABC_NM_RAD", 1),
        "C": ("STIFFNESS_ABC_NM_RAD", 2),
    }.items():
        assert f"parametrize(CartDOF.{axis}).setStiffness({array}[{i}])" in source
    assert "parametrize(CartDOF.ALL).setDamping(DAMPING_RATIO)" in source
    assert "setNullSpaceStiffness(NULL_SPACE_STIFFNESS_NM_RAD)" in source
    call = re.search(r"setMaxControlForce\(([^;]+)\);", source)
    assert call is not None
    args = [a.strip() for a in call.group(1).split(",")]
    forces = [f"MAX_FORCE_XYZ_N[{i}]" for i in range(3)]
    torques = [f"MAX_TORQUE_ABC_NM[{i}]" for i in range(3)]
    assert args == [*forces, *torques, "true"]  # true: exceeding the limit stops the motion


def test_the_twin_runs_the_same_impedance():
    cfg = ImpedanceConfig()
    assert cfg.stiffness == app.STIFFNESS_N_M + app.STIFFNESS_NM_RAD
    assert cfg.damping_ratio == app.DAMPING_RATIO
    assert cfg.max_force_n == app.MAX_FORCE_N and cfg.max_torque_nm == app.MAX_TORQUE_NM


def test_speed_and_force_limits(source):
    assert _constant(source, "SPEED_FRACTION") == app.SPEED_FRACTION == 0.025
    assert _constant(source, "GRASP_FORCE_LIMIT_N") == app.GRASP_FORCE_LIMIT_N
    speeds = _constant(source, "MAX_AXIS_SPEED_DEG_S")
    assert speeds == app.MAX_JOINT_SPEED_DEG_S
    assert "SPEED_FRACTION * MAX_AXIS_SPEED_DEG_S[i]" in source
    assert "createSpatialForceCondition(grasp, GRASP_FORCE_LIMIT_N)" in source
    assert ".breakWhen(tooHard)" in source


def test_readme_states_it_is_not_compiled_and_lists_the_safety_speeds():
    readme = (SUNRISE / "README.md").read_text(encoding="utf-8")
    assert "has not been compiled" in readme
    for j, max_speed_deg_s in zip(lbr.JOINTS, app.MAX_JOINT_SPEED_DEG_S, strict=True):
        value = f"{app.SPEED_FRACTION * max_speed_deg_s:g}"
        assert value in readme, f"{j.name}'s {value} deg/s is not in the safety configuration step"


def test_a_lost_connection_holds_then_lowers_along_the_line_at_the_speed_limit(source):
    """robot/sunrise/README.md, step 4: what the controller does when the host vanishes."""
    from dummyarm.twin.serve import READY_WAIT_S

    assert _constant(source, "SESSION_WAIT_S") == READY_WAIT_S
    assert _constant(source, "MAX_AXIS_SPEED_DEG_S") == app.MAX_JOINT_SPEED_DEG_S
    assert _constant(source, "LOST_HOLD_MS") > 0
    lost = source[source.index("FRISessionState.COMMANDING_ACTIVE") :]
    hold = lost.index("positionHold(impedance(), LOST_HOLD_MS")
    lower = lost.index(
        "lin(rest).setJointVelocityRel(SPEED_FRACTION).setMode(impedance()).breakWhen(tooHard)"
    )
    assert hold < lower  # hold first, then lower
    assert "Frame rest = lbr.getCurrentCartesianPosition(grasp)" in source  # before the hold starts
    forced = source[
        source.index("getFiredBreakConditionInfo() != null") : source.index(
            "FRISessionState.COMMANDING_ACTIVE"
        )
    ]
    assert "return;" in forced and "lin(" not in forced  # after a force end: hold only


def test_the_host_bounds_its_commands_by_the_applications_speeds():
    from dummyarm.robot.fri.client import FriStream

    limits = app.speed_limit_rad_s()
    assert limits == tuple(app.SPEED_FRACTION * math.radians(v) for v in app.MAX_JOINT_SPEED_DEG_S)
    with FriStream(port=0, host="127.0.0.1", commanding=True) as client:
        assert client.speed_limit_rad_s == limits  # what the reply process holds each reply to
