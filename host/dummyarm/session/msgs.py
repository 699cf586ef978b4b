"""The ROS 2 message types a session's MCAP uses, as the `ros2msg` schema texts ROS tools expect.

Only standard types, so `ros2 bag play`, Foxglove and rerun open the file without extra packages:

- `std_msgs/msg/UInt8MultiArray` for raw wire units (a serial frame, an FRI datagram, a CAN frame):
  `data` holds the bytes exactly as received; `layout.dim[0].label` names the source.
- `sensor_msgs/msg/JointState` for the dummy's calibrated joint angles (rad).
- `geometry_msgs/msg/PoseStamped` for the robot's TCP (frame `robot_base`) and the grasp pose
  (frame `sagittal`).
- `tf2_msgs/msg/TFMessage` on `/tf_static` (the sagittal frame, the TCP on the flange, the dummy
  placed at the grasp) and `/tf` (the robot's and the dummy's links from their joints).
- `sensor_msgs/msg/JointState` also for the robot's measured joints (position rad, effort = the
  measured torque, Nm) and, during `identify`, the commanded joints.
- `geometry_msgs/msg/WrenchStamped` for the wrench at the TCP from FRI's external joint torques.
- `std_msgs/msg/String` on `/robot_description` (the URDF, `dummyarm.capture.urdf`).
- `rcl_interfaces/msg/Log` for the identification's events (phases, the stop), the type ROS
  tools show in their log views.
- `dummyarm_msgs/msg/ArmEstimate` for the online estimate: the one type of our own, its
  definition embedded in the file (ARM_ESTIMATE below), so mcap-ros2-support, rosbags and
  Foxglove decode it without a package; only `ros2 bag play` needs the package built to publish it.
"""

from __future__ import annotations

from typing import Any

SEPARATOR = "=" * 80

_TIME = """int32 sec
uint32 nanosec"""

_HEADER = """builtin_interfaces/Time stamp
string frame_id"""

_POINT = """float64 x
float64 y
float64 z"""

_QUATERNION = """float64 x 0
float64 y 0
float64 z 0
float64 w 1"""

_VECTOR3 = _POINT

_POSE = """Point position
Quaternion orientation"""

_TRANSFORM = """Vector3 translation
Quaternion rotation"""


def _msgdef(main: str, *deps: tuple[str, str]) -> str:
    parts = [main]
    for name, text in deps:
        parts.append(f"{SEPARATOR}\nMSG: {name}\n{text}")
    return "\n".join(parts)


UINT8_MULTI_ARRAY = (
    "std_msgs/msg/UInt8MultiArray",
    _msgdef(
        "MultiArrayLayout layout\nuint8[] data",
        ("std_msgs/MultiArrayLayout", "MultiArrayDimension[] dim\nuint32 data_offset"),
        ("std_msgs/MultiArrayDimension", "string label\nuint32 size\nuint32 stride"),
    ),
)

JOINT_STATE = (
    "sensor_msgs/msg/JointState",
    _msgdef(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort",
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
    ),
)

POSE_STAMPED = (
    "geometry_msgs/msg/PoseStamped",
    _msgdef(
        "std_msgs/Header header\nPose pose",
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
        ("geometry_msgs/Pose", _POSE),
        ("geometry_msgs/Point", _POINT),
        ("geometry_msgs/Quaternion", _QUATERNION),
    ),
)

TF_MESSAGE = (
    "tf2_msgs/msg/TFMessage",
    _msgdef(
        "geometry_msgs/TransformStamped[] transforms",
        (
            "geometry_msgs/TransformStamped",
            "std_msgs/Header header\nstring child_frame_id\nTransform transform",
        ),
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
        ("geometry_msgs/Transform", _TRANSFORM),
        ("geometry_msgs/Vector3", _VECTOR3),
        ("geometry_msgs/Quaternion", _QUATERNION),
    ),
)

STRING = ("std_msgs/msg/String", "string data")

_WRENCH = """Vector3 force
Vector3 torque"""

WRENCH_STAMPED = (
    "geometry_msgs/msg/WrenchStamped",
    _msgdef(
        "std_msgs/Header header\nWrench wrench",
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
        ("geometry_msgs/Wrench", _WRENCH),
        ("geometry_msgs/Vector3", _VECTOR3),
    ),
)

LOG = (
    "rcl_interfaces/msg/Log",
    _msgdef(
        "byte DEBUG=10\nbyte INFO=20\nbyte WARN=30\nbyte ERROR=40\nbyte FATAL=50\n"
        "builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\nstring file\n"
        "string function\nuint32 line",
        ("builtin_interfaces/Time", _TIME),
    ),
)
LOG_INFO, LOG_WARN = 20, 30

# The online estimate of `identify` at one robot sample, in the sagittal frame S (mm, deg). A
# half-width is the estimator's 95 % interval; NaN while it has none. `l1_determined` is the
# estimator's own flag for l_h1, `determined` the stop rule's verdict (both intervals within the
# targets, an elbow that moved, plausible lengths).
ARM_ESTIMATE = (
    "dummyarm_msgs/msg/ArmEstimate",
    _msgdef(
        "std_msgs/Header header\n"
        "float64 l1_mm\nfloat64 l1_halfwidth_mm\nfloat64 l2_mm\nfloat64 l2_halfwidth_mm\n"
        "float64 shoulder_x_mm\nfloat64 shoulder_z_mm\nfloat64 elbow_x_mm\nfloat64 elbow_z_mm\n"
        "float64 q1_deg\nfloat64 q2_deg\nfloat64 elbow_travel_mm\n"
        "bool l1_determined\nbool determined",
        ("std_msgs/Header", _HEADER),
        ("builtin_interfaces/Time", _TIME),
    ),
)

ALL_TYPES = (
    UINT8_MULTI_ARRAY,
    JOINT_STATE,
    POSE_STAMPED,
    TF_MESSAGE,
    STRING,
    WRENCH_STAMPED,
    LOG,
    ARM_ESTIMATE,
)

# Topics and frame ids of a session.
# fri_foreign: the first datagram of each sender that is not the FRI controller (never decoded)
RAW_TOPICS = {
    "serial": "/raw/serial",
    "fri": "/raw/fri",
    "can": "/raw/can",
    "fri_foreign": "/raw/fri_foreign",
}
JOINTS_TOPIC = "/dummy/joint_states"
TCP_TOPIC = "/robot/tcp_pose"
GRASP_TOPIC = "/grasp/pose"
TF_STATIC_TOPIC = "/tf_static"
TF_TOPIC = "/tf"
ROBOT_JOINTS_TOPIC = "/robot/joint_states"
COMMAND_TOPIC = "/robot/joint_command"
WRENCH_TOPIC = "/robot/grasp_wrench"
DESCRIPTION_TOPIC = "/robot_description"
ESTIMATE_TOPIC = "/identify/estimate"
EVENTS_TOPIC = "/identify/events"
# Topics fed by more than one stream (the robot's links and the dummy's on /tf)
MERGED_TOPICS = (TF_TOPIC,)
# Latched in ROS 2 (transient local): a late subscriber, and `ros2 bag play`, still gets them.
LATCHED_TOPICS = (TF_STATIC_TOPIC, DESCRIPTION_TOPIC)
BASE_FRAME = "robot_base"
SAGITTAL_FRAME = "sagittal"
TCP_FRAME = "tcp"


def stamp(t_ns: int) -> dict:
    """builtin_interfaces/Time from ns (floor division keeps negative times well formed)."""
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def raw_message(source: str, data: bytes) -> dict:
    n = len(data)
    return {"layout": {"dim": [{"label": source, "size": n, "stride": n}], "data_offset": 0}, "data": data}


def joint_state(
    t_ns: int, names: list[str], angles_rad: list[float], effort: list[float] | None = None
) -> dict:
    return {
        "header": {"stamp": stamp(t_ns), "frame_id": ""},
        "name": names,
        "position": angles_rad,
        "velocity": [],
        "effort": effort or [],
    }


def wrench_stamped(t_ns: int, frame_id: str, force_n: list[float], torque_nm: list[float]) -> dict:
    fx, fy, fz = (float(v) for v in force_n)
    tx, ty, tz = (float(v) for v in torque_nm)
    return {
        "header": {"stamp": stamp(t_ns), "frame_id": frame_id},
        "wrench": {"force": {"x": fx, "y": fy, "z": fz}, "torque": {"x": tx, "y": ty, "z": tz}},
    }


def log(t_ns: int, level: int, name: str, text: str) -> dict:
    return {
        "stamp": stamp(t_ns),
        "level": level,
        "name": name,
        "msg": text,
        "file": "",
        "function": "",
        "line": 0,
    }


def transform(t_ns: int, parent: str, child: str, translation_m: Any, quaternion_wxyz: Any) -> dict:
    """geometry_msgs/TransformStamped: `child`'s pose in `parent`."""
    w, x, y, z = (float(v) for v in quaternion_wxyz)
    tx, ty, tz = (float(v) for v in translation_m)
    return {
        "header": {"stamp": stamp(t_ns), "frame_id": parent},
        "child_frame_id": child,
        "transform": {
            "translation": {"x": tx, "y": ty, "z": tz},
            "rotation": {"x": x, "y": y, "z": z, "w": w},
        },
    }


def pose_stamped(t_ns: int, frame_id: str, position_m: list[float], quaternion_wxyz: list[float]) -> dict:
    w, x, y, z = (float(v) for v in quaternion_wxyz)
    px, py, pz = (float(v) for v in position_m)
    return {
        "header": {"stamp": stamp(t_ns), "frame_id": frame_id},
        "pose": {"position": {"x": px, "y": py, "z": pz}, "orientation": {"x": x, "y": y, "z": z, "w": w}},
    }


def tf_static(
    t_ns: int, parent: str, child: str, translation_m: list[float], quaternion_wxyz: list[float]
) -> dict:
    return {"transforms": [transform(t_ns, parent, child, translation_m, quaternion_wxyz)]}
