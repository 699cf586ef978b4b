"""The twin's scene as MJCF, generated from hardware/params.toml.

World frame: the table surface is z = 0, the robot base stands on it at the origin, and the dummy
lies on it with its sagittal plane parallel to the robot's XZ plane (as in the paper's Section
IV-B). The arm lies extended from the shoulder towards -x, so the identification path of eq. 3
(towards +x, +z from the grasp) lifts the forearm about the elbow and towards the shoulder.

The dummy's six hinges are the CAD's (dummyarm.hardware.layout.key_dimensions: axis points and
directions, the ring centre), with params.toml's ranges and what each resists turning with (dry
friction, damping, armature: the pots' catalogue torque, the bearings' design value, the wrist
damper; params.toml [friction]); positive shoulder and elbow flexion lift the arm. Its bodies'
masses, centres of mass and inertias are the CAD's too (dummyarm.twin.inertials: printed parts,
lead shot, bought parts). Only the elbow and wrist blocks touch the
table (the bone shafts and the ring are thinner than the blocks); the robot and gripper do not
collide. The grasp is a weld between the gripper's grasp site and the ring site: the stable,
no-slip grasp the paper assumes, made stiff (time constant 2 ms, impedance 0.99-0.999) because
even a 0.3 deg rotational give under the forearm's weight biases the estimators. The ring site
is turned 180 deg about the forearm axis so that the grasp frame welded to it has +x along the
forearm towards the hand and +z down into the forearm (the tool pointing down), the frame
dummyarm.arm.frame reads the sagittal plane from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dummyarm.params import HardwareParams
from dummyarm.twin import lbr
from dummyarm.twin.inertials import BodyInertial, dummy_inertials
from dummyarm.twin.person import Person

# Where the dummy's shoulder flexion axis sits on the table (m): to the robot's right (-y), far
# enough out that the robot reaches the grasp of every paper length and the lifted forearm.
SHOULDER_XY_M = (0.50, -0.45)
# Where the dummy sits for `dummyarm identify` (the host's joint-position overlay): the LBR reaches
# the whole eq. 3 line within its joint limits from here (docs/identify.md, "The twin as the robot
# application"); at SHOULDER_XY_M the line needs A6 past its range at 60-65 % of its length.
IDENTIFY_SHOULDER_XY_M = (0.05, -0.60)
TABLE_FRICTION = 0.6  # PLA on a laminated bench top
TIMESTEP_S = 0.001  # the controller's 1 kHz
TISSUE_CARRIER_KG = 0.02  # the ring's carrier on a person's tissue: light, so the springs set the give


@dataclass(frozen=True)
class Layout:
    """Derived dimensions of the scene in metres (world frame)."""

    l1_m: float
    l2_m: float
    forearm_m: float
    hand_m: float
    bone_radius_m: float
    shoulder_pos_m: tuple[float, float, float]
    block_radius_m: float  # elbow and wrist blocks: their radius is the rest height of the axis
    ring_radius_m: float
    ring_half_width_m: float

    def rest_guess_rad(self, shoulder_min_rad: float) -> tuple[float, float]:
        """Shoulder and elbow flexion of the arm lying on the table, as a start for settling.

        The elbow block rests on the table unless the shoulder's extension stop holds the humerus
        higher (a tall shoulder mount); the forearm then slopes from the elbow to the wrist block.
        """
        drop = self.shoulder_pos_m[2] - self.block_radius_m
        q1 = max(-math.asin(min(drop / self.l1_m, 1.0)), shoulder_min_rad)
        elbow_height = self.shoulder_pos_m[2] + self.l1_m * math.sin(q1)
        forearm = -math.asin(min((elbow_height - self.block_radius_m) / self.forearm_m, 1.0))
        return q1, max(forearm - q1, 0.0)


def layout(params: HardwareParams, shoulder_xy_m: tuple[float, float] = SHOULDER_XY_M) -> Layout:
    return Layout(
        l1_m=params.l1_mm / 1000,
        l2_m=params.l2_mm / 1000,
        forearm_m=params.forearm_length_mm / 1000,
        hand_m=params.hand_length_mm / 1000,
        bone_radius_m=params.bone_diameter_mm / 2000,
        shoulder_pos_m=(*shoulder_xy_m, params.shoulder_height_mm / 1000),
        block_radius_m=params.elbow_rest_height_mm / 1000,
        ring_radius_m=params.ring["diameter_mm"] / 2000,
        ring_half_width_m=params.ring["width_mm"] / 2000,
    )


def placed_for_abduction(
    params: HardwareParams, shoulder_xy_m: tuple[float, float], abduction_rad: float
) -> tuple[float, float]:
    """Where the shoulder goes so that the abducted arm's ring lies where it does at abduction 0.

    A lab seats the subject so that the robot reaches the grasp; abduction turns the extended arm
    about the vertical away from the robot (at 40 deg the ring leaves the LBR's reach). The twin
    seats it so only where the robot cannot reach it from the usual seat (sim.Twin).
    """
    if abduction_rad == 0.0:
        return shoulder_xy_m
    from dummyarm.hardware.layout import key_dimensions

    reach_m = key_dimensions(params)["ring_centre_mm"][0] / 1000  # the ring along the extended arm
    # the arm extends along -x; abduction a turns it to (-cos a, -sin a) (heading -180 deg + a)
    dx, dy = math.cos(abduction_rad) - 1.0, math.sin(abduction_rad)
    return (shoulder_xy_m[0] + reach_m * dx, shoulder_xy_m[1] + reach_m * dy)


def _mount_quat(heading_rad: float) -> str:
    """The shoulder mount's orientation: the CAD frame turned 180 deg about z (the arm extends
    towards -x), and by `heading_rad` more where the subject is seated turned (twin.seat)."""
    half = (math.pi + heading_rad) / 2.0
    return f"{math.cos(half):.9g} 0 0 {math.sin(half):.9g}"


def _inertial(body: BodyInertial) -> str:
    """The CAD's mass, centre of mass and inertia of one body (dummyarm.twin.inertials)."""
    pos = " ".join(f"{c:.9g}" for c in body.centre_m)
    full = " ".join(f"{v:.9g}" for v in body.inertia_kg_m2)
    return f'<inertial pos="{pos}" mass="{body.mass_kg:.9g}" fullinertia="{full}"/>'


def _v(mm: tuple[float, ...], minus_mm: tuple[float, ...] = (0.0, 0.0, 0.0)) -> str:
    return " ".join(f"{(a - b) / 1000:.9g}" for a, b in zip(mm, minus_mm, strict=True))


def _joint(params: HardwareParams, name: str, cad: dict, body_mm: tuple[float, float, float]) -> str:
    """A hinge at the CAD's joint axis (origin and direction), with params.toml's range, friction,
    damping and armature."""
    frame = cad["joints"][name]
    joint = params.joint(name)
    lo, hi = joint.range_deg
    axis = " ".join(f"{a:g}" for a in frame["axis"])
    return (
        f'<joint name="{name}" class="dummy" pos="{_v(frame["origin_mm"], body_mm)}" axis="{axis}" '
        f'range="{lo:g} {hi:g}" frictionloss="{joint.friction_nm:.9g}" damping="{joint.damping_nms:.9g}" '
        f'armature="{joint.armature_kg_m2:.9g}"/>'
    )


def _person_joints(person: Person | None) -> tuple[str, str, str]:
    """(the shoulder's slide joint, the ring carrier's open tag, its close) for a person, else empty.

    The shoulder centre rises on a vertical slide coupled to the flexion (scene's equality); the
    ring rides on the tissue: a light carrier body on two radial springs, whose travel is the
    tissue's thickness.
    """
    if person is None or person.is_dummy:
        return "", "", ""
    rise = ""
    if person.shoulder_rise_mm > 0.0:
        rise = '<joint name="shoulder_rise" type="slide" axis="0 0 1" damping="1" armature="0.01"/>'
    if person.tissue_mm <= 0.0:
        return rise, "", ""
    k, t = person.tissue_stiffness_n_m, person.tissue_mm / 1000.0
    damping = 2.0 * math.sqrt(k * TISSUE_CARRIER_KG)  # critical: tissue does not ring
    springs = "".join(
        f'<joint name="tissue_{a}" type="slide" axis="{axis}" stiffness="{k:.6g}" damping="{damping:.6g}" '
        f'range="{-t:.6g} {t:.6g}" armature="0.001"/>'
        for a, axis in (("y", "0 1 0"), ("z", "0 0 1"))
    )
    inertial = f'<inertial pos="0 0 0" mass="{TISSUE_CARRIER_KG}" diaginertia="1e-6 1e-6 1e-6"/>'
    carrier = f'<body name="tissue">{springs}{inertial}'
    return rise, carrier, "</body>"


def dummy_body(
    params: HardwareParams,
    shoulder_xy_m: tuple[float, float] = SHOULDER_XY_M,
    person: Person | None = None,
    heading_rad: float = 0.0,
) -> str:
    """The dummy: a fixed shoulder mount, humerus (3 shoulder hinges), forearm (flexion, pronation), hand.

    Inside the arm the coordinates are the CAD's assembly frame (dummyarm.hardware.layout:
    origin on the shoulder flexion axis, +x along the extended arm), so every joint axis and the
    ring sit where the printed parts put them; the arm's root body turns that frame 180 deg about
    z onto the world (the arm extends towards -x).
    """
    from dummyarm.hardware.layout import key_dimensions

    cad = key_dimensions(params)
    mass = dummy_inertials(params)
    g = layout(params, shoulder_xy_m)
    r, rb = g.bone_radius_m, g.block_radius_m
    xs, ys, zs = g.shoulder_pos_m
    elbow_mm = cad["elbow_flexion_axis_mm"]
    wrist_mm = cad["wrist_axis_mm"]
    ring_mm = cad["ring_centre_mm"]
    l1, fore = elbow_mm[0] / 1000, (wrist_mm[0] - elbow_mm[0]) / 1000
    shoulder = (0.0, 0.0, 0.0)
    rise, carrier, carrier_end = _person_joints(person)
    ring_pos = _v(ring_mm, elbow_mm)
    ring_at = ' pos="0 0 0"' if carrier else f' pos="{ring_pos}"'
    if carrier:
        carrier = carrier.replace('<body name="tissue">', f'<body name="tissue" pos="{ring_pos}">')
    return f"""
<body name="shoulder_mount" pos="{xs:.6g} {ys:.6g} {zs:.6g}" quat="{_mount_quat(heading_rad)}">
  <geom class="visual" type="box" size="0.045 0.04 {zs / 2:.6g}" pos="-0.03 0 {-zs / 2:.6g}"/>
  <body name="humerus">
    {rise}
    {_joint(params, "shoulder_abduction", cad, shoulder)}
    {_joint(params, "shoulder_rotation", cad, shoulder)}
    {_joint(params, "shoulder_flexion", cad, shoulder)}
    {_inertial(mass["humerus"])}
    <site name="shoulder"/>
    <geom class="dummy" type="capsule" size="{r:.6g}" fromto="0 0 0 {l1:.6g} 0 0"/>
    <geom name="elbow_block" class="dummy" type="sphere" size="{rb:.6g}" pos="{l1:.6g} 0 0"/>
    <site name="elbow" pos="{l1:.6g} 0 0"/>
    <body name="forearm" pos="{_v(elbow_mm)}">
      {_joint(params, "elbow_flexion", cad, elbow_mm)}
      {_joint(params, "forearm_pronation", cad, elbow_mm)}
      {_inertial(mass["forearm"])}
      <geom class="dummy" type="capsule" size="{r:.6g}" fromto="0 0 0 {fore:.6g} 0 0"/>
      {carrier}
      <geom name="ring" class="visual" type="cylinder" size="{g.ring_radius_m:.6g} {g.ring_half_width_m:.6g}"
           {ring_at} euler="0 90 0" rgba="0.9 0.6 0.1 1"/>
      <site name="ring"{ring_at} quat="0 1 0 0" size="0.01"/>
      {carrier_end}
      <body name="hand" pos="{_v(wrist_mm, elbow_mm)}">
        {_joint(params, "wrist_flexion", cad, wrist_mm)}
        {_inertial(mass["hand"])}
        <geom name="wrist_block" class="dummy" type="sphere" size="{rb:.6g}"/>
        <geom class="dummy" type="box" size="{g.hand_m / 2:.6g} 0.04 0.012" pos="{g.hand_m / 2:.6g} 0 0"/>
      </body>
    </body>
  </body>
</body>"""


def _rise_coupling(params: HardwareParams, shoulder_xy_m: tuple[float, float], person: Person | None) -> str:
    """The shoulder slide's equality: rise = c (q_flexion - q_rest), zero on the table."""
    if person is None or person.shoulder_rise_mm <= 0.0:
        return ""
    q_rest, _ = layout(params, shoulder_xy_m).rest_guess_rad(math.radians(params.joints[2].range_deg[0]))
    c = person.rise_m_per_rad
    return (
        f'<joint joint1="shoulder_rise" joint2="shoulder_flexion" polycoef="{-c * q_rest:.9g} {c:.9g} 0 0 0" '
        'solref="0.002 1"/>'
    )


def scene(
    params: HardwareParams,
    shoulder_xy_m: tuple[float, float] = SHOULDER_XY_M,
    person: Person | None = None,
    heading_rad: float = 0.0,
) -> str:
    """The whole scene as an MJCF string: table, dummy, LBR iiwa 7 with gripper, and the grasp weld
    (with `person`, the person's rising shoulder and tissue at the ring)."""
    return f"""<mujoco model="dummyarm_twin">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="{TIMESTEP_S}" integrator="implicitfast" cone="elliptic"/>
  <default>
    <default class="dummy">
      <geom contype="0" conaffinity="2" friction="{TABLE_FRICTION} 0.005 0.0001" rgba="0.85 0.85 0.8 1"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" mass="0"/>
    </default>
    {lbr.DEFAULT_CLASS}
  </default>
  <worldbody>
    <light pos="0 -0.5 2" dir="0 0 -1"/>
    <geom name="table" type="box" size="1.2 1.0 0.02" pos="0.2 -0.3 -0.02" contype="2" conaffinity="0"
          friction="{TABLE_FRICTION} 0.005 0.0001" rgba="0.6 0.5 0.4 1"/>
    {lbr.mjcf_body((0.0, 0.0, 0.0))}
    {dummy_body(params, shoulder_xy_m, person, heading_rad)}
  </worldbody>
  <equality>
    <weld name="grasp" site1="grasp" site2="ring" solref="0.002 1" solimp="0.99 0.999 0.001"/>
    {_rise_coupling(params, shoulder_xy_m, person)}
  </equality>
  <actuator>
    {lbr.actuators()}
  </actuator>
</mujoco>"""
