"""The bench as one URDF (the LBR iiwa 7 and the dummy), and its links' transforms for /tf.

A session publishes this on `/robot_description` and the links on `/tf` and `/tf_static`, so
Foxglove's 3D panel (and RViz with the bag played) draws the robot and the dummy moving. One tree:

- `robot_base` → `iiwa_link_1` … `iiwa_link_7` (joints A1..A7: origins, axes and limits of
  `dummyarm.robot.kinematics`, speeds of `dummyarm.robot.lbr_application`, docs/sources.md's
  table) → `flange` → `tcp` (the session's TCP transform). A geometric model: no inertials and
  effort 0 (the dynamics are the twin's MJCF, which the capture layer does not import). A CAN
  arm has no model here: its `tcp` is a floating child of `robot_base`, placed by the recorded
  pose. The dummy's joints are passive: effort and velocity 0.
- `robot_base` → `sagittal` (floating: set at the grasp, on /tf_static) → `dummy_base` (floating:
  the dummy placed so that its ring is at the TCP at the grasp) → the dummy's six joints, named as
  in hardware/params.toml, with the geometry of `dummyarm.capture.skeleton` (lengths from
  params.toml): shoulder flexion axis `shoulder_height_mm` above the table, abduction about z,
  rotation about x, flexion about −y, the elbow l1 along the humerus, the ring l2 along the
  forearm, the wrist `forearm_length_mm`, the finger tips `hand_length_mm` beyond it.

Visuals are primitives (cylinders, spheres, boxes): no meshes to ship or fetch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from xml.sax.saxutils import quoteattr

import numpy as np

from dummyarm.params import HardwareParams
from dummyarm.robot import kinematics, lbr_application
from dummyarm.session import msgs

ROBOT_JOINT_NAMES = tuple(f"A{i}" for i in range(1, kinematics.N_JOINTS + 1))
ROBOT_LINKS = (msgs.BASE_FRAME, *(f"iiwa_link_{i}" for i in range(1, 8)))
FLANGE_FRAME = "flange"
DUMMY_BASE = "dummy_base"
# (joint name in params.toml, parent link, child link, origin in the parent (m, from params), axis)
_DUMMY_CHAIN = (
    ("shoulder_abduction", DUMMY_BASE, "dummy_shoulder_yaw", "shoulder_height", (0, 0, 1)),
    ("shoulder_rotation", "dummy_shoulder_yaw", "dummy_shoulder_roll", None, (1, 0, 0)),
    ("shoulder_flexion", "dummy_shoulder_roll", "dummy_humerus", None, (0, -1, 0)),
    ("elbow_flexion", "dummy_humerus", "dummy_elbow", "l1", (0, -1, 0)),
    ("forearm_pronation", "dummy_elbow", "dummy_forearm", None, (1, 0, 0)),
    ("wrist_flexion", "dummy_forearm", "dummy_hand", "forearm_length", (0, -1, 0)),
)
_ORANGE, _GREY, _SKIN, _BLUE = "1 0.45 0.1 1", "0.6 0.6 0.6 1", "0.93 0.8 0.66 1", "0.2 0.4 0.9 1"


def _v(values: Sequence[float]) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


def _dummy_origin_m(params: HardwareParams, key: str | None) -> tuple[float, float, float]:
    if key is None:
        return (0.0, 0.0, 0.0)
    if key == "shoulder_height":
        return (0.0, 0.0, params.shoulder_height_mm * 1e-3)
    return (getattr(params, f"{key}_mm") * 1e-3, 0.0, 0.0)


def _link(name: str, *visuals: str, inertial: str = "") -> str:
    return f'  <link name="{name}">{inertial}{"".join(visuals)}</link>\n'


def _visual(
    geometry: str, rgba: str, xyz: Sequence[float] = (0, 0, 0), rpy: Sequence[float] = (0, 0, 0)
) -> str:
    return (
        f'<visual><origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/><geometry>{geometry}</geometry>'
        f'<material name="c{rgba.replace(" ", "_")}"><color rgba="{rgba}"/></material></visual>'
    )


def _cylinder_along(vector_m: Sequence[float], radius_m: float, rgba: str) -> str:
    """A cylinder from the link's origin to `vector_m` (URDF cylinders lie along their z)."""
    v = np.asarray(vector_m, float)
    length = float(np.linalg.norm(v))
    pitch = math.atan2(math.hypot(v[0], v[1]), v[2])
    yaw = math.atan2(v[1], v[0])
    return _visual(f'<cylinder radius="{radius_m:g}" length="{length:.9g}"/>', rgba, v / 2, (0, pitch, yaw))


def _joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: Sequence[float],
    extra: str = "",
    rpy: Sequence[float] = (0, 0, 0),
) -> str:
    return (
        f'  <joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>{extra}</joint>\n'
    )


def _robot_part(tcp_offset_m: Sequence[float], tcp_quaternion_wxyz: Sequence[float]) -> str:
    parts = []
    origins = kinematics.JOINT_ORIGINS_M
    for i in range(kinematics.N_JOINTS + 1):  # robot_base and the seven links after A1..A7
        to_next = origins[i] if i < kinematics.N_JOINTS else kinematics.FLANGE_FROM_A7_M
        visuals = [_cylinder_along(to_next, 0.055, _ORANGE if i % 2 else _GREY)]
        visuals.append(_visual('<sphere radius="0.065"/>', _GREY))
        parts.append(_link(ROBOT_LINKS[i], *visuals))
    for i, name in enumerate(ROBOT_JOINT_NAMES):
        limit = kinematics.JOINT_LIMITS_RAD[i]
        extra = (
            f'<axis xyz="{_v(kinematics.JOINT_AXES[i])}"/><limit lower="{-limit:.9g}" upper="{limit:.9g}" '
            f'effort="0" velocity="{lbr_application.MAX_SPEED_RAD_S[i]:.9g}"/>'
        )
        parts.append(_joint(name, "revolute", ROBOT_LINKS[i], ROBOT_LINKS[i + 1], origins[i], extra))
    # the gripper between flange and TCP, so the robot visibly holds the ring
    gripper = _cylinder_along(tcp_offset_m, 0.02, _GREY) if np.linalg.norm(tcp_offset_m) > 0 else ""
    parts.append(_link(FLANGE_FRAME, _visual('<cylinder radius="0.04" length="0.02"/>', _GREY), gripper))
    parts.append(_joint("flange_joint", "fixed", ROBOT_LINKS[-1], FLANGE_FRAME, kinematics.FLANGE_FROM_A7_M))
    parts.append(_link(msgs.TCP_FRAME, _visual('<sphere radius="0.012"/>', _BLUE)))
    rpy = _rpy(np.asarray(tcp_quaternion_wxyz, float))
    parts.append(_joint("tcp_joint", "fixed", FLANGE_FRAME, msgs.TCP_FRAME, tcp_offset_m, rpy=rpy))
    return "".join(parts)


def _rpy(quaternion_wxyz: np.ndarray) -> tuple[float, float, float]:
    from scipy.spatial.transform import Rotation

    q = quaternion_wxyz / np.linalg.norm(quaternion_wxyz)
    roll, pitch, yaw = Rotation.from_quat(q, scalar_first=True).as_euler("xyz")  # URDF: fixed-axis xyz
    return float(roll), float(pitch), float(yaw)


def _dummy_part(params: HardwareParams) -> str:
    bone = params.bone_diameter_mm * 1e-3 / 2
    ring = params.ring
    l1, l2 = params.l1_mm * 1e-3, params.l2_mm * 1e-3
    fore, hand = params.forearm_length_mm * 1e-3, params.hand_length_mm * 1e-3
    h = params.shoulder_height_mm * 1e-3
    links = {
        DUMMY_BASE: _link(
            DUMMY_BASE, _visual(f'<box size="0.05 0.05 {h - 0.03:.9g}"/>', _GREY, (0, 0, (h - 0.03) / 2))
        ),
        "dummy_shoulder_yaw": _link("dummy_shoulder_yaw", _visual('<sphere radius="0.03"/>', _SKIN)),
        "dummy_shoulder_roll": _link("dummy_shoulder_roll"),
        "dummy_humerus": _link("dummy_humerus", _cylinder_along((l1, 0, 0), bone, _SKIN)),
        "dummy_elbow": _link("dummy_elbow", _visual('<sphere radius="0.025"/>', _SKIN)),
        "dummy_forearm": _link("dummy_forearm", _cylinder_along((fore, 0, 0), bone * 0.8, _SKIN)),
        "dummy_hand": _link(
            "dummy_hand", _visual(f'<box size="{hand:.9g} 0.08 0.025"/>', _SKIN, (hand / 2, 0, 0))
        ),
    }
    parts = list(links.values())
    for name, parent, child, origin, axis in _DUMMY_CHAIN:
        lo, hi = (math.radians(v) for v in params.joint(name).range_deg)
        extra = f'<axis xyz="{_v(axis)}"/><limit lower="{lo:.9g}" upper="{hi:.9g}" effort="0" velocity="0"/>'
        parts.append(_joint(name, "revolute", parent, child, _dummy_origin_m(params, origin), extra))
    ring_visual = _visual(
        f'<cylinder radius="{ring["diameter_mm"] * 5e-4:.9g}" length="{ring["width_mm"] * 1e-3:.9g}"/>',
        _BLUE,
        rpy=(0, math.pi / 2, 0),
    )
    parts.append(_link("dummy_ring", ring_visual))
    parts.append(_joint("ring_joint", "fixed", "dummy_forearm", "dummy_ring", (l2, 0, 0)))
    parts.append(_link("dummy_fingertips"))
    parts.append(_joint("fingertips_joint", "fixed", "dummy_hand", "dummy_fingertips", (hand, 0, 0)))
    return "".join(parts)


def bench_urdf(
    params: HardwareParams | None,
    robot: str | None,
    tcp_offset_m: Sequence[float] = (0.0, 0.0, 0.15),
    tcp_quaternion_wxyz: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
) -> str:
    """The URDF of a session: `robot` "lbr_iiwa7" (FRI), "pose" (a CAN arm's TCP) or None; the
    dummy when `params` is given."""
    parts = [f'<?xml version="1.0"?>\n<robot name={quoteattr("dummyarm_bench")}>\n']
    root = msgs.BASE_FRAME
    if robot == "lbr_iiwa7":
        parts.append(_robot_part(tcp_offset_m, tcp_quaternion_wxyz))
    elif robot is not None:
        parts.append(_link(root))
        parts.append(_link(msgs.TCP_FRAME, _visual('<sphere radius="0.02"/>', _BLUE)))
        parts.append(_joint("tcp_pose", "floating", root, msgs.TCP_FRAME, (0, 0, 0)))
    if params is not None:
        if robot is None:  # the dummy alone: its base is the root
            parts.append(_dummy_part(params))
        else:
            parts.append(_link(msgs.SAGITTAL_FRAME))
            parts.append(_joint("sagittal_frame", "floating", root, msgs.SAGITTAL_FRAME, (0, 0, 0)))
            parts.append(_dummy_part(params))
            parts.append(_joint("dummy_placement", "floating", msgs.SAGITTAL_FRAME, DUMMY_BASE, (0, 0, 0)))
    parts.append("</robot>\n")
    return "".join(parts)


def _axis_angle_wxyz(axis: Sequence[float], angle_rad: float) -> tuple[float, float, float, float]:
    s = math.sin(angle_rad / 2)
    return (math.cos(angle_rad / 2), axis[0] * s, axis[1] * s, axis[2] * s)


# as Python floats: these are unpacked seven times per /tf message
_ROBOT_ORIGINS_M = [tuple(o) for o in kinematics.JOINT_ORIGINS_M.tolist()]
_ROBOT_AXES = [tuple(a) for a in kinematics.JOINT_AXES.tolist()]


def robot_transforms(t_ns: int, joints_rad: Sequence[float]) -> list[dict]:
    """/tf for the LBR's seven joints at `joints_rad` (stamp `t_ns`, UNIX epoch)."""
    return [
        msgs.transform(
            t_ns, ROBOT_LINKS[i], ROBOT_LINKS[i + 1], _ROBOT_ORIGINS_M[i], _axis_angle_wxyz(axis, q)
        )
        for i, (axis, q) in enumerate(
            zip(_ROBOT_AXES, np.asarray(joints_rad, dtype=float).tolist(), strict=True)
        )
    ]


def robot_static_transforms(
    t_ns: int, tcp_offset_m: Sequence[float], tcp_quaternion_wxyz: Sequence[float]
) -> list[dict]:
    """/tf_static for the LBR's fixed joints: the flange on link 7, the TCP on the flange."""
    return [
        msgs.transform(
            t_ns, ROBOT_LINKS[-1], FLANGE_FRAME, kinematics.FLANGE_FROM_A7_M, (1.0, 0.0, 0.0, 0.0)
        ),
        msgs.transform(t_ns, FLANGE_FRAME, msgs.TCP_FRAME, tcp_offset_m, tcp_quaternion_wxyz),
    ]


def dummy_transforms(t_ns: int, params: HardwareParams, angles_rad: dict[str, float]) -> list[dict]:
    """/tf for the dummy's six joints, angles by joint name (rad)."""
    return [
        msgs.transform(
            t_ns, parent, child, _dummy_origin_m(params, origin), _axis_angle_wxyz(axis, angles_rad[name])
        )
        for name, parent, child, origin, axis in _DUMMY_CHAIN
    ]


def dummy_static_transforms(t_ns: int, params: HardwareParams) -> list[dict]:
    """/tf_static for the dummy's fixed links: the ring on the forearm, the finger tips on the hand."""
    return [
        msgs.transform(t_ns, "dummy_forearm", "dummy_ring", (params.l2_mm * 1e-3, 0, 0), (1, 0, 0, 0)),
        msgs.transform(
            t_ns, "dummy_hand", "dummy_fingertips", (params.hand_length_mm * 1e-3, 0, 0), (1, 0, 0, 0)
        ),
    ]
