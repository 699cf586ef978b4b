"""LBR iiwa 7 R800 forward kinematics against hand-derived poses, scipy and MuJoCo."""

import mujoco
import numpy as np
import pytest
from dummyarm.errors import DummyarmError
from dummyarm.robot import kinematics as k
from scipy.spatial.transform import Rotation

RNG = np.random.default_rng(7)
RANDOM_POSES = RNG.uniform(-1, 1, size=(20, 7)) * k.JOINT_LIMITS_RAD


def test_straight_up_flange_height_is_the_sum_of_the_link_lengths():
    pose = k.flange_pose(np.zeros(7))
    np.testing.assert_allclose(pose[:3, 3], [0.0, 0.0, 0.34 + 0.40 + 0.40 + 0.126], atol=1e-12)
    np.testing.assert_allclose(pose[:3, :3], np.eye(3), atol=1e-12)


def test_a2_at_90_deg_lays_the_arm_along_x():
    # Above A2 the arm (0.926 m, y offsets cancelling) tips about +y onto +x, at A2's height.
    pose = k.flange_pose(np.array([0, np.pi / 2, 0, 0, 0, 0, 0]))
    np.testing.assert_allclose(pose[:3, 3], [0.926, 0.0, 0.34], atol=1e-12)
    np.testing.assert_allclose(pose[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)


def test_a4_turns_about_minus_y():
    # A4 sits at z = 0.74; the 0.526 m above it swings to -x for a positive angle (axis -y).
    pose = k.flange_pose(np.array([0, 0, 0, np.pi / 2, 0, 0, 0]))
    np.testing.assert_allclose(pose[:3, 3], [-0.526, 0.0, 0.74], atol=1e-12)


def test_tcp_offset_is_along_the_flange_z_axis():
    q = np.array([0, np.pi / 2, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(k.tcp_pose(q)[:3, 3], [0.926 + 0.15, 0.0, 0.34], atol=1e-12)
    tcp = k.TcpTransform(offset_m=(0.01, 0.0, 0.2), quaternion_wxyz=(np.cos(0.4), 0, 0, np.sin(0.4)))
    pose = k.tcp_pose(q, tcp)
    np.testing.assert_allclose(pose, k.flange_pose(q) @ tcp.matrix, atol=1e-12)
    np.testing.assert_allclose(Rotation.from_matrix(tcp.matrix[:3, :3]).as_rotvec(), [0, 0, 0.8], atol=1e-12)


def _scipy_chain(q, tcp_offset):
    """The URDF chain composed a second way: scipy rotations and explicit translations."""
    rotation, position = Rotation.identity(), np.zeros(3)
    for origin, axis, angle in zip(k.JOINT_ORIGINS_M, k.JOINT_AXES, q, strict=True):
        position = position + rotation.apply(origin)
        rotation = rotation * Rotation.from_rotvec(axis * angle)
    position = position + rotation.apply(k.FLANGE_FROM_A7_M + np.asarray(tcp_offset))
    return position, rotation


@pytest.mark.parametrize("q", RANDOM_POSES[:8])
def test_random_poses_agree_with_scipy_composition(q):
    position, rotation = _scipy_chain(q, k.DEFAULT_TCP_OFFSET_M)
    pose = k.tcp_pose(q)
    np.testing.assert_allclose(pose[:3, 3], position, atol=1e-12)
    np.testing.assert_allclose(pose[:3, :3], rotation.as_matrix(), atol=1e-12)


def _scipy_frames(q):
    """Every joint's frame and its axis in the base frame, composed the scipy way."""
    rotation, position, frames = Rotation.identity(), np.zeros(3), []
    for origin, axis, angle in zip(k.JOINT_ORIGINS_M, k.JOINT_AXES, q, strict=True):
        position = position + rotation.apply(origin)
        rotation = rotation * Rotation.from_rotvec(axis * angle)
        frames.append((rotation, position, rotation.apply(axis)))
    return frames


@pytest.mark.parametrize("q", RANDOM_POSES)
def test_the_float_chain_equals_the_scipy_composition_to_1e12(q):
    """The chain on Python floats (every joint's frame, the flange, the Jacobian) against the
    same chain composed with scipy's rotations and numpy's cross product."""
    tcp = k.TcpTransform(offset_m=(0.01, -0.02, 0.15), quaternion_wxyz=(np.cos(0.3), 0.0, np.sin(0.3), 0.0))
    frames = _scipy_frames(q)
    poses = k.joint_frames(q)
    for pose, (rotation, position, _) in zip(poses, frames, strict=False):
        np.testing.assert_allclose(pose[:3, :3], rotation.as_matrix(), rtol=0, atol=1e-12)
        np.testing.assert_allclose(pose[:3, 3], position, rtol=0, atol=1e-12)
    flange = frames[-1][1] + frames[-1][0].apply(k.FLANGE_FROM_A7_M)
    np.testing.assert_allclose(poses[-1][:3, 3], flange, rtol=0, atol=1e-12)
    np.testing.assert_allclose(k.flange_pose(q), poses[-1], rtol=0, atol=1e-12)
    p_tcp = flange + frames[-1][0].apply(tcp.offset_m)
    expected = np.array([np.concatenate([np.cross(w, p_tcp - p), w]) for _, p, w in frames]).T
    np.testing.assert_allclose(k.jacobian(q, tcp), expected, rtol=0, atol=1e-12)


def _mjcf():
    bodies = ""
    for i, (origin, axis) in enumerate(zip(k.JOINT_ORIGINS_M, k.JOINT_AXES, strict=True)):
        bodies += (
            f'<body name="link{i + 1}" pos="{" ".join(map(str, origin))}">'
            f'<joint name="A{i + 1}" axis="{" ".join(map(str, axis))}"/>'
            '<inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>'
        )
    flange = " ".join(map(str, k.FLANGE_FROM_A7_M))
    bodies += f'<site name="flange" pos="{flange}"/>' + "</body>" * 7
    return f"<mujoco><worldbody>{bodies}</worldbody></mujoco>"


def test_random_poses_agree_with_mujoco():
    model = mujoco.MjModel.from_xml_string(_mjcf())
    data = mujoco.MjData(model)
    for q in RANDOM_POSES:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pose = k.flange_pose(q)
        np.testing.assert_allclose(pose[:3, 3], data.site("flange").xpos, atol=1e-9)
        np.testing.assert_allclose(pose[:3, :3], data.site("flange").xmat.reshape(3, 3), atol=1e-9)


def test_jacobian_agrees_with_mujoco_at_the_tcp():
    mjcf = _mjcf().replace('<site name="flange"', '<site name="tcp" pos="0 0 0.185"/><site name="flange"')
    model = mujoco.MjModel.from_xml_string(mjcf)
    data = mujoco.MjData(model)
    jacp, jacr = np.zeros((3, 7)), np.zeros((3, 7))
    for q in RANDOM_POSES[:5]:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, jacp, jacr, model.site("tcp").id)
        jac = k.jacobian(q)  # default TCP: 0.15 m beyond the flange, 0.035 m beyond A7
        np.testing.assert_allclose(jac[:3], jacp, atol=1e-9)
        np.testing.assert_allclose(jac[3:], jacr, atol=1e-9)


def test_jacobian_matches_finite_differences_of_the_tcp_pose():
    q = RANDOM_POSES[3]
    jac = k.jacobian(q)
    step = 1e-6
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = step
        plus, minus = k.tcp_pose(q + dq), k.tcp_pose(q - dq)
        np.testing.assert_allclose(jac[:3, i], (plus[:3, 3] - minus[:3, 3]) / (2 * step), atol=1e-8)
        # angular velocity: skew part of dR R^T
        d_rot = (plus[:3, :3] - minus[:3, :3]) / (2 * step) @ k.tcp_pose(q)[:3, :3].T
        np.testing.assert_allclose(jac[3:, i], [d_rot[2, 1], d_rot[0, 2], d_rot[1, 0]], atol=1e-7)


def test_position_quaternion_round_trip():
    pose = k.tcp_pose(RANDOM_POSES[5])
    position, quat = k.pose_to_position_quaternion(pose)
    assert quat[0] >= 0 and np.isclose(np.linalg.norm(quat), 1.0)
    rotation = Rotation.from_quat(quat, scalar_first=True)
    np.testing.assert_allclose(rotation.as_matrix(), pose[:3, :3], atol=1e-12)
    np.testing.assert_allclose(position, pose[:3, 3])


def test_the_rotation_vector_is_scipys_at_every_angle_up_to_pi():
    rng = np.random.default_rng(11)
    rotations = list(Rotation.random(300, random_state=2))
    for angle in (0.0, 1e-9, 1e-4, 9.9e-4, 1.01e-3, 0.5, 3.0, np.pi - 1e-7):
        axes = rng.normal(size=(10, 3))
        rotations += [Rotation.from_rotvec(angle * a / np.linalg.norm(a)) for a in axes]
    # and the IK's own case: one FK rotation against another
    rotations += [
        Rotation.from_matrix(k.tcp_pose(a)[:3, :3] @ k.tcp_pose(b)[:3, :3].T)
        for a, b in RANDOM_POSES.reshape(10, 2, 7)
    ]
    for rotation in rotations:
        m = rotation.as_matrix()
        np.testing.assert_allclose(
            k.rotation_vector(m), Rotation.from_matrix(m).as_rotvec(), rtol=0, atol=1e-12
        )


@pytest.mark.parametrize("bad", [np.zeros(6), np.zeros((7, 1)), np.array([0, 0, np.nan, 0, 0, 0, 0])])
def test_bad_joint_vectors_raise_a_clear_error(bad):
    with pytest.raises(DummyarmError, match="joint"):
        k.tcp_pose(bad)


def test_bad_tcp_transform_raises_a_clear_error():
    with pytest.raises(DummyarmError, match="quaternion"):
        k.TcpTransform(quaternion_wxyz=(0, 0, 0, 0))
    with pytest.raises(DummyarmError, match="offset"):
        k.TcpTransform(offset_m=(0, 0))
