"""Forward kinematics of the KUKA LBR iiwa 7 R800 and the flange-to-TCP transform.

The joint chain is the public lbr_description URDF as tabulated in docs/sources.md: each
joint is a pure translation from its parent followed by a rotation about one body axis. The
robot's TCP is the centre of the gripper's grasp (the dummy's ring), which the estimators take
as the wrist point of the paper's Section III-A; the paper's robot path is this pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from dummyarm.errors import DummyarmError

N_JOINTS = 7

# Joint origin in the parent link frame (m) and rotation axis in the joint frame (docs/sources.md).
JOINT_ORIGINS_M = np.array(
    [
        [0.0, 0.0, 0.1475],
        [0.0, -0.0105, 0.1925],
        [0.0, 0.0105, 0.2075],
        [0.0, 0.0105, 0.1925],
        [0.0, -0.0105, 0.2075],
        [0.0, -0.0707, 0.1925],
        [0.0, 0.0707, 0.091],
    ]
)
JOINT_AXES = np.array(
    [
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ]
)
FLANGE_FROM_A7_M = np.array([0.0, 0.0, 0.035])
JOINT_LIMITS_RAD = np.radians([170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0])

# The gripper's grasp centre seen from the flange: 0.15 m along the flange's z axis, no
# rotation. A lab measures its own gripper and passes a TcpTransform (docs/robot.md).
DEFAULT_TCP_OFFSET_M = (0.0, 0.0, 0.15)


def _turn_plan() -> tuple[tuple[int, float, float, float, float], ...]:
    """Per joint: which body axis it turns about (0 x, 1 y, 2 z), the axis's sign, its origin (m)."""
    plan = []
    for origin, axis in zip(JOINT_ORIGINS_M, JOINT_AXES, strict=True):
        about = int(np.flatnonzero(axis)[0])
        plan.append((about, float(axis[about]), *(float(v) for v in origin)))
    return tuple(plan)


_PLAN = _turn_plan()
_FLANGE = tuple(float(v) for v in FLANGE_FROM_A7_M)

# A frame on the chain as 12 floats: the rotation's columns x, y, z (3 each), then the position.
Frame = tuple[float, float, float, float, float, float, float, float, float, float, float, float]


def _check_joints(joints_rad: np.ndarray) -> list[float]:
    q = np.asarray(joints_rad, dtype=float)
    if q.shape != (N_JOINTS,):
        raise DummyarmError(f"the LBR iiwa 7 has {N_JOINTS} joints; got joint values of shape {q.shape}")
    values = q.tolist()
    if not all(map(math.isfinite, values)):
        raise DummyarmError(f"joint angles must be finite numbers; got {values}")
    return values


def _chain(joints_rad: np.ndarray) -> list[Frame]:
    """The frames after joints A1..A7 in the base frame, composed on Python floats.

    Every joint is a translation then a turn about one body axis, so a turn mixes just two of the
    rotation's columns: 7 joints cost a few hundred float operations, where numpy's 4x4 products
    cost a microsecond a call on arrays this small (FK runs several times for every FRI message).
    """
    ax, ay, az, bx, by, bz, cx, cy, cz = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    px = py = pz = 0.0
    frames = []
    for (about, sign, ox, oy, oz), angle in zip(_PLAN, _check_joints(joints_rad), strict=True):
        px += ax * ox + bx * oy + cx * oz
        py += ay * ox + by * oy + cy * oz
        pz += az * ox + bz * oy + cz * oz
        co, si = math.cos(angle), sign * math.sin(angle)
        if about == 2:  # about z: x' = c x + s y, y' = c y - s x
            ax, ay, az, bx, by, bz = (
                co * ax + si * bx, co * ay + si * by, co * az + si * bz,
                co * bx - si * ax, co * by - si * ay, co * bz - si * az,
            )  # fmt: skip
        elif about == 1:  # about y: z' = c z + s x, x' = c x - s z
            cx, cy, cz, ax, ay, az = (
                co * cx + si * ax, co * cy + si * ay, co * cz + si * az,
                co * ax - si * cx, co * ay - si * cy, co * az - si * cz,
            )  # fmt: skip
        else:  # about x: y' = c y + s z, z' = c z - s y
            bx, by, bz, cx, cy, cz = (
                co * bx + si * cx, co * by + si * cy, co * bz + si * cz,
                co * cx - si * bx, co * cy - si * by, co * cz - si * bz,
            )  # fmt: skip
        frames.append((ax, ay, az, bx, by, bz, cx, cy, cz, px, py, pz))
    return frames


def _moved(frame: Frame, offset: tuple[float, float, float]) -> Frame:
    """`frame` translated by `offset` along its own axes."""
    ax, ay, az, bx, by, bz, cx, cy, cz, px, py, pz = frame
    ox, oy, oz = offset
    return (
        ax, ay, az, bx, by, bz, cx, cy, cz,
        px + ax * ox + bx * oy + cx * oz, py + ay * ox + by * oy + cy * oz, pz + az * ox + bz * oy + cz * oz,
    )  # fmt: skip


def _matrix(frame: Frame) -> np.ndarray:
    ax, ay, az, bx, by, bz, cx, cy, cz, px, py, pz = frame
    return np.array([[ax, bx, cx, px], [ay, by, cy, py], [az, bz, cz, pz], [0.0, 0.0, 0.0, 1.0]])


def joint_frames(joints_rad: np.ndarray) -> np.ndarray:
    """Base-frame poses (8, 4, 4) of the frames after joints A1..A7 and of the flange."""
    frames = _chain(joints_rad)
    frames.append(_moved(frames[-1], _FLANGE))
    return np.array([_matrix(f) for f in frames])


def flange_pose(joints_rad: np.ndarray) -> np.ndarray:
    """Base-frame pose (4, 4) of the flange for 7 joint angles (rad)."""
    return _matrix(_moved(_chain(joints_rad)[-1], _FLANGE))


@dataclass(frozen=True)
class TcpTransform:
    """The TCP (grasp centre) in the flange frame: a translation (m) and a rotation."""

    offset_m: tuple[float, float, float] = DEFAULT_TCP_OFFSET_M
    quaternion_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    matrix: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        offset = np.asarray(self.offset_m, dtype=float)
        quat = np.asarray(self.quaternion_wxyz, dtype=float)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise DummyarmError(f"TCP offset must be three finite numbers in m; got {self.offset_m}")
        norm = np.linalg.norm(quat) if quat.shape == (4,) else 0.0
        if not np.isfinite(norm) or norm < 1e-9:
            raise DummyarmError(
                f"TCP rotation must be a non-zero quaternion w, x, y, z; got {self.quaternion_wxyz}"
            )
        m = np.eye(4)
        m[:3, :3] = Rotation.from_quat(quat / norm, scalar_first=True).as_matrix()
        m[:3, 3] = offset
        object.__setattr__(self, "matrix", m)


_DEFAULT_TCP = TcpTransform()


def tcp_pose(joints_rad: np.ndarray, tcp: TcpTransform | None = None) -> np.ndarray:
    """Base-frame pose (4, 4) of the TCP: flange pose composed with the flange-to-TCP transform."""
    return flange_pose(joints_rad) @ (tcp or _DEFAULT_TCP).matrix


def jacobian(joints_rad: np.ndarray, tcp: TcpTransform | None = None) -> np.ndarray:
    """Geometric Jacobian (6, 7) at the TCP: rows vx, vy, vz, wx, wy, wz in the base frame."""
    frames = _chain(joints_rad)
    to_tcp = (tcp or _DEFAULT_TCP).matrix[:3, 3].tolist()
    tx, ty, tz = _moved(frames[-1], (_FLANGE[0] + to_tcp[0], _FLANGE[1] + to_tcp[1], _FLANGE[2] + to_tcp[2]))[
        9:
    ]
    columns = []
    for (about, sign, *_), frame in zip(_PLAN, frames, strict=True):
        # a joint's axis in the base frame: its own column of the frame after it (a turn keeps it)
        wx, wy, wz = (sign * v for v in frame[3 * about : 3 * about + 3])
        rx, ry, rz = tx - frame[9], ty - frame[10], tz - frame[11]
        columns.append((wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx, wx, wy, wz))
    return np.array(columns).T


def _shepperd_wxyz(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """A quaternion w, x, y, z (not yet normalised) of a 3x3 rotation, by Shepperd's method."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation.tolist()
    trace = r00 + r11 + r22
    if trace > 0.0:
        s = 0.5 / math.sqrt(trace + 1.0)
        return 0.25 / s, (r21 - r12) * s, (r02 - r20) * s, (r10 - r01) * s
    if r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        return (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    if r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        return (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
    return (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s


def pose_to_position_quaternion(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split a 4x4 pose into a position (3,) and a unit quaternion (4,) scalar first, w >= 0.

    Shepperd's method on Python floats: one pose per FRI message, where scipy's Rotation costs
    about 300 us a call and MuJoCo's would tie the robot to the simulator.
    """
    quat = np.array(_shepperd_wxyz(pose[:3, :3]))
    quat /= np.linalg.norm(quat)
    if quat[0] < 0:
        quat = -quat
    return pose[:3, 3].copy(), quat


def rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """The rotation vector (3,) of a 3x3 rotation: its axis times its angle (rad, at most pi).

    What scipy's `Rotation.from_matrix(m).as_rotvec()` gives, on Python floats: the IK's pose
    error asks for one per iteration, several per FRI message, where scipy's costs ~50 us.
    """
    w, x, y, z = _shepperd_wxyz(rotation)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0:  # the shorter way round: angle <= pi
        norm = -norm
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    angle = 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), w)
    if angle <= 1e-3:  # angle / sin(angle / 2) by its series, as scipy does there
        angle2 = angle * angle
        scale = 2.0 + angle2 / 12.0 + 7.0 * angle2 * angle2 / 2880.0
    else:
        scale = angle / math.sin(angle / 2.0)
    return np.array([scale * x, scale * y, scale * z])
