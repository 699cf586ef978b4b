"""The bench's URDF read as a URDF reader reads it (XML, origins, rpy, axes), against the robot's
forward kinematics and the dummy's skeleton, and the /tf transforms against both."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from dummyarm import params as hw
from dummyarm.capture import urdf
from dummyarm.capture.skeleton import skeleton_mm
from dummyarm.robot import kinematics
from dummyarm.session import msgs
from scipy.spatial.transform import Rotation

TCP = kinematics.TcpTransform((0.01, -0.02, 0.15), (0.9238795, 0.0, 0.3826834, 0.0))


def _matrix(xyz, rotation) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = rotation.as_matrix()
    m[:3, 3] = xyz
    return m


def _urdf_fk(text: str, positions: dict[str, float]) -> dict[str, np.ndarray]:
    """Every link's pose in the root, from the XML alone (floating joints at identity)."""
    root = ET.fromstring(text)
    links = [link.get("name") for link in root.findall("link")]
    joints = root.findall("joint")
    children = [j.find("child").get("link") for j in joints]
    assert len(set(links)) == len(links) and len(set(children)) == len(children)
    [base] = [name for name in links if name not in children]  # one tree, one root
    poses = {base: np.eye(4)}
    pending = list(joints)
    while pending:
        j = pending.pop(0)
        parent, child = j.find("parent").get("link"), j.find("child").get("link")
        if parent not in poses:
            pending.append(j)
            continue
        origin = j.find("origin")
        xyz = [float(v) for v in origin.get("xyz").split()]
        rpy = [float(v) for v in origin.get("rpy").split()]
        t = _matrix(xyz, Rotation.from_euler("xyz", rpy))  # URDF: fixed axes, roll then pitch then yaw
        if j.get("type") == "revolute":
            axis = np.array([float(v) for v in j.find("axis").get("xyz").split()])
            t = t @ _matrix([0, 0, 0], Rotation.from_rotvec(axis * positions.get(j.get("name"), 0.0)))
        poses[child] = poses[parent] @ t
    assert set(poses) == set(links)
    return poses


def _tf_fk(transforms: list[dict], root: str) -> dict[str, np.ndarray]:
    by_child = {t["child_frame_id"]: t for t in transforms}
    poses = {root: np.eye(4)}

    def pose(frame: str) -> np.ndarray:
        if frame not in poses:
            t = by_child[frame]
            tr, r = t["transform"]["translation"], t["transform"]["rotation"]
            local = _matrix([tr["x"], tr["y"], tr["z"]], Rotation.from_quat([r["x"], r["y"], r["z"], r["w"]]))
            poses[frame] = pose(t["header"]["frame_id"]) @ local
        return poses[frame]

    for child in by_child:
        pose(child)
    return poses


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_robot_in_the_urdf_and_on_tf_is_the_kinematics_tcp(seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1, 1, 7) * kinematics.JOINT_LIMITS_RAD
    text = urdf.bench_urdf(hw.load(), "lbr_iiwa7", TCP.offset_m, TCP.quaternion_wxyz)
    poses = _urdf_fk(text, dict(zip(urdf.ROBOT_JOINT_NAMES, q, strict=True)))
    expected = kinematics.tcp_pose(q, TCP)
    np.testing.assert_allclose(poses[msgs.TCP_FRAME], expected, atol=1e-7)
    np.testing.assert_allclose(poses[urdf.FLANGE_FRAME], kinematics.flange_pose(q), atol=1e-9)
    tf = urdf.robot_transforms(0, q) + urdf.robot_static_transforms(0, TCP.offset_m, TCP.quaternion_wxyz)
    np.testing.assert_allclose(_tf_fk(tf, msgs.BASE_FRAME)[msgs.TCP_FRAME], expected, atol=1e-7)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dummy_in_the_urdf_and_on_tf_is_the_skeleton(seed):
    params = hw.load().with_lengths(l1_mm=330.0, l2_mm=180.0)
    rng = np.random.default_rng(seed)
    ranges = np.radians([j.range_deg for j in params.joints])
    angles = rng.uniform(ranges[:, 0], ranges[:, 1])
    by_name = {j.name: float(a) for j, a in zip(params.joints, angles, strict=True)}
    points_m = skeleton_mm(params, angles)[0] * 1e-3  # shoulder, elbow, ring, wrist, finger tips
    frames = ("dummy_humerus", "dummy_elbow", "dummy_ring", "dummy_hand", "dummy_fingertips")
    poses = _urdf_fk(urdf.bench_urdf(params, None), by_name)
    for frame, point in zip(frames, points_m, strict=True):
        np.testing.assert_allclose(poses[frame][:3, 3], point, atol=1e-9, err_msg=frame)
    tf = urdf.dummy_transforms(0, params, by_name) + urdf.dummy_static_transforms(0, params)
    tf_poses = _tf_fk(tf, urdf.DUMMY_BASE)
    for frame, point in zip(frames, points_m, strict=True):
        np.testing.assert_allclose(tf_poses[frame][:3, 3], point, atol=1e-9, err_msg=frame)


def test_the_bench_is_one_tree_with_the_dummy_under_the_sagittal_frame():
    text = urdf.bench_urdf(hw.load(), "lbr_iiwa7")
    root = ET.fromstring(text)
    joints = {j.get("name"): j for j in root.findall("joint")}
    assert joints["sagittal_frame"].get("type") == "floating"
    assert joints["dummy_placement"].find("parent").get("link") == msgs.SAGITTAL_FRAME
    assert {j.name for j in hw.load().joints} <= set(joints)
    limits = joints["A4"].find("limit")
    assert float(limits.get("upper")) == pytest.approx(np.radians(120))
    # a CAN arm: no model, its TCP placed by the recorded pose
    can = ET.fromstring(urdf.bench_urdf(hw.load(), "pose"))
    assert {j.get("name"): j.get("type") for j in can.findall("joint")}["tcp_pose"] == "floating"
