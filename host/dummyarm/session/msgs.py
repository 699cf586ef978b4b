"""The ROS 2 message types a session's MCAP uses, as the `ros2msg` schema texts ROS tools expect.

Only standard types, so `ros2 bag play`, Foxglove and rerun open the file without extra packages:

- `std_msgs/msg/UInt8MultiArray` for raw wire units (a serial frame, an FRI datagram, a CAN frame):
  `data` holds the bytes exactly as received; `layout.dim[0].label` names the source.
- `sensor_msgs/msg/JointState` for the dummy's calibrated joint angles (rad).
- `geometry_msgs/msg/PoseStamped` for the robot's TCP (frame `robot_base`) and the grasp pose
  (frame `sagittal`).
- `tf2_msgs/msg/TFMessage` on `/tf_static` for the sagittal frame in the robot base frame.
"""

from __future__ import annotations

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
BASE_FRAME = "robot_base"
SAGITTAL_FRAME = "sagittal"


def stamp(t_ns: int) -> dict:
    """builtin_interfaces/Time from ns (floor division keeps negative times well formed)."""
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def raw_message(source: str, data: bytes) -> dict:
    n = len(data)
    return {"layout": {"dim": [{"label": source, "size": n, "stride": n}], "data_offset": 0}, "data": data}


def joint_state(t_ns: int, names: list[str], angles_rad: list[float]) -> dict:
    return {
        "header": {"stamp": stamp(t_ns), "frame_id": ""},
        "name": names,
        "position": angles_rad,
        "velocity": [],
        "effort": [],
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
    w, x, y, z = (float(v) for v in quaternion_wxyz)
    tx, ty, tz = (float(v) for v in translation_m)
    return {
        "transforms": [
            {
                "header": {"stamp": stamp(t_ns), "frame_id": parent},
                "child_frame_id": child,
                "transform": {
                    "translation": {"x": tx, "y": ty, "z": tz},
                    "rotation": {"x": x, "y": y, "z": z, "w": w},
                },
            }
        ]
    }
