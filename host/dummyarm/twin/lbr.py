"""The KUKA LBR iiwa 7 R800 as MJCF, from the public lbr_description URDF (tabulated in docs/sources.md).

All joints revolute; the zero configuration is the arm pointing straight up. Torque limits are the
manufacturer's (176/176/110/110/110/40/40 Nm); the speed limits are the robot application's
(`dummyarm.robot.lbr_application`). Every
moving body carries MuJoCo's gravcomp, routed through the motors (actuatorgravcomp): that is the
controller's g(q) of eq. 12, computed by the physics and limited by the motors' torque range.

Besides the torque motors the robot carries the 1 kHz feedback of its impedance controller as
MuJoCo actuators (their gains are the controller's to set, `dummyarm.twin.controller`): a posture
spring per joint, and six Cartesian springs and six dampers between the gripper's `grasp_error`
site and the world's `setpoint` site, the set point x_d. Each joint's total actuator torque,
gravity included, is limited to its rated torque (actuatorfrcrange).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class LbrJoint:
    name: str
    origin_m: tuple[float, float, float]  # joint origin in the parent link's frame
    axis: tuple[float, float, float]
    limit_deg: float  # symmetric +- range
    max_torque_nm: float


@dataclass(frozen=True)
class LbrLink:
    mass_kg: float
    com_m: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]  # ixx iyy izz ixy ixz iyz, kg m^2


JOINTS: tuple[LbrJoint, ...] = (
    LbrJoint("A1", (0.0, 0.0, 0.1475), (0, 0, 1), 170, 176),
    LbrJoint("A2", (0.0, -0.0105, 0.1925), (0, 1, 0), 120, 176),
    LbrJoint("A3", (0.0, 0.0105, 0.2075), (0, 0, 1), 170, 110),
    LbrJoint("A4", (0.0, 0.0105, 0.1925), (0, -1, 0), 120, 110),
    LbrJoint("A5", (0.0, -0.0105, 0.2075), (0, 0, 1), 170, 110),
    LbrJoint("A6", (0.0, -0.0707, 0.1925), (0, 1, 0), 120, 40),
    LbrJoint("A7", (0.0, 0.0707, 0.091), (0, 0, 1), 175, 40),
)
FLANGE_FROM_A7_M = (0.0, 0.0, 0.035)

LINKS: tuple[LbrLink, ...] = (
    LbrLink(4.855658, (-0.012857, 0.0, 0.069964), (0.017839, 0.022294, 0.021334, 0.0, 0.000781, 0.0)),
    LbrLink(3.394011, (0.0, -0.034819, 0.123299), (0.021383, 0.020403, 0.007563, 0.0, 0.0, 0.003797)),
    LbrLink(4.031991, (0.0, 0.039793, 0.086944), (0.031697, 0.03008, 0.009666, 0.0, 0.0, 0.005889)),
    LbrLink(3.394011, (0.0, 0.034819, 0.123299), (0.021383, 0.020403, 0.007563, 0.0, 0.0, -0.003797)),
    LbrLink(4.031989, (0.0, -0.039793, 0.086944), (0.031695, 0.030079, 0.009665, 0.0, 0.0, -0.005889)),
    LbrLink(1.529239, (0.0, -0.029824, 0.076267), (0.008485, 0.007136, 0.003848, 0.0, 0.0, 0.002806)),
    LbrLink(2.403626, (0.0, 0.07102, 0.00495), (0.007067, 0.006804, 0.004629, 0.0, 0.0, 0.000311)),
    LbrLink(0.259474, (0.000003, -0.000002, 0.013782), (0.000171, 0.000171, 0.000299, 0.0, 0.0, 0.0)),
)

LIMIT_RAD: tuple[float, ...] = tuple(math.radians(j.limit_deg) for j in JOINTS)

# A parallel gripper on the flange (mass of a typical 2-finger pHRI gripper); its grasp frame (the
# TCP that dummyarm.robot.kinematics streams by default) sits on the tool axis with the flange's
# orientation, so its +x runs along the forearm from the elbow towards the hand (dummyarm.arm.frame).
GRIPPER_MASS_KG = 0.9
GRIPPER_COM_M = (0.0, 0.0, 0.05)
TOOL_LENGTH_M = 0.15  # flange to the grasp centre along the tool axis
# Defaults of the "lbr" class: visual-only geoms, reflected rotor inertia and viscous joint friction.
DEFAULT_CLASS = (
    '<default class="lbr"><geom contype="0" conaffinity="0" mass="0" rgba="1 0.45 0.1 1"/>'
    '<joint damping="0.5" armature="0.1"/></default>'
)


def _fmt(v: tuple[float, ...] | list[float]) -> str:
    return " ".join(f"{x:.9g}" for x in v)


def _inertial(link: LbrLink) -> str:
    ixx, iyy, izz, ixy, ixz, iyz = link.inertia
    return (
        f'<inertial pos="{_fmt(link.com_m)}" mass="{link.mass_kg:.9g}" '
        f'fullinertia="{_fmt((ixx, iyy, izz, ixy, ixz, iyz))}"/>'
    )


def mjcf_body(base_pos_m: tuple[float, float, float]) -> str:
    """The robot's kinematic tree (link_0 .. link_7, gripper and grasp site) as an MJCF <body>."""
    parts = [
        # the impedance set point x_d (turned to the impedance frame; the controller moves it)
        '<site name="setpoint" size="0.005" rgba="0 0.6 1 0.5"/>',
        f'<body name="lbr_link_0" pos="{_fmt(base_pos_m)}">',
        _inertial(LINKS[0]),
    ]
    parts.append('<geom class="lbr" type="cylinder" size="0.07 0.075" pos="0 0 0.075"/>')
    for i, joint in enumerate(JOINTS, start=1):
        lo, hi = -joint.limit_deg, joint.limit_deg
        parts.append(f'<body name="lbr_link_{i}" pos="{_fmt(joint.origin_m)}" gravcomp="1">')
        parts.append(
            f'<joint name="lbr_{joint.name}" axis="{_fmt(joint.axis)}" range="{lo} {hi}" '
            f'actuatorgravcomp="true" actuatorfrcrange="{-joint.max_torque_nm} {joint.max_torque_nm}"/>'
        )
        parts.append(_inertial(LINKS[i]))
        nxt = JOINTS[i].origin_m if i < len(JOINTS) else FLANGE_FROM_A7_M
        parts.append(f'<geom class="lbr" type="capsule" size="0.06" fromto="0 0 0 {_fmt(nxt)}"/>')
    parts.append(f'<body name="gripper" pos="{_fmt(FLANGE_FROM_A7_M)}" gravcomp="1">')
    parts.append(
        f'<inertial pos="{_fmt(GRIPPER_COM_M)}" mass="{GRIPPER_MASS_KG}" diaginertia="0.003 0.003 0.002"/>'
    )
    parts.append('<geom class="lbr" type="box" size="0.04 0.06 0.04" pos="0 0 0.04"/>')
    parts.append(
        f'<geom class="lbr" type="box" size="0.01 0.012 0.04" pos="0 0.045 {TOOL_LENGTH_M - 0.03}"/>'
    )
    parts.append(
        f'<geom class="lbr" type="box" size="0.01 0.012 0.04" pos="0 -0.045 {TOOL_LENGTH_M - 0.03}"/>'
    )
    parts.append(f'<site name="grasp" pos="0 0 {TOOL_LENGTH_M}" size="0.01"/>')
    # the grasp turned by conj(F R_d) (F the impedance frame): its orientation against the set
    # point site, turned to F, is R R_d^T in F, the pose error's rotation of eq. 12
    parts.append(f'<site name="grasp_error" pos="0 0 {TOOL_LENGTH_M}" size="0.005" group="5"/>')
    parts.append("</body>" * (len(JOINTS) + 2))
    return "\n".join(parts)


CARTESIAN_AXES = ("x", "y", "z", "rx", "ry", "rz")


def actuators() -> str:
    """The robot's actuators, in this order: a torque motor per joint (limited to its rated torque),
    a posture spring per joint, the Cartesian springs along the impedance frame's axes, six Cartesian
    dampers.

    The springs and dampers act between the gripper's `grasp_error` site and the `setpoint` site;
    their activations integrate their controls (the set point's advance along a chord, and the
    damped velocity), so that the set point moves inside the physics step. Gains, the dampers'
    directions and the posture are set by the controller.
    """
    motors = [
        f'<motor name="tau_{j.name}" joint="lbr_{j.name}" ctrlrange="{-j.max_torque_nm} {j.max_torque_nm}"/>'
        for j in JOINTS
    ]
    posture = [f'<general name="posture_{j.name}" joint="lbr_{j.name}" biastype="affine"/>' for j in JOINTS]
    unit = [" ".join("1" if k == i else "0" for k in range(6)) for i in range(6)]
    site = 'site="grasp_error" refsite="setpoint" dyntype="integrator" biastype="affine"'
    springs = [
        f'<general name="spring_{a}" {site} gear="{g}" forcerange="-1 1"/>'
        for a, g in zip(CARTESIAN_AXES, unit, strict=True)
    ]
    dampers = [f'<general name="damper_{i}" {site} gear="{g}"/>' for i, g in enumerate(unit)]
    return "\n".join(motors + posture + springs + dampers)


def robot_only_mjcf() -> str:
    """The LBR iiwa 7 with its gripper and motors, nothing else: what the controller may know."""
    return f"""<mujoco model="lbr_iiwa7_controller">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.001"/>
  <default>{DEFAULT_CLASS}</default>
  <worldbody>{mjcf_body((0.0, 0.0, 0.0))}</worldbody>
  <actuator>{actuators()}</actuator>
</mujoco>"""
