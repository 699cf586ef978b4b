"""Reading a session directory back, once: the decoded streams as arrays, the grasp path, the truth.

Times: every `t_ns` array is the sample instant on the host clock (the device clock mapped by
its `dummyarm.timeline.DeviceTimeline` during capture, as written in each message's header
stamp); `t_host_ns` is when the host received it. The grasp path is the series capture computed
and wrote as /grasp/pose (`dummyarm.arm.frame.grasp_poses`, at the robot's pose times from the
grasp on): what `estimate` fits, `export` writes and Foxglove shows are the same numbers. Its t_s
counts from the grasp time that set S. The truth's joint angles are the dummy's, interpolated at
the path's times.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dummyarm.arm.frame import SagittalFrame, frame_at_grasp, psi_in_plane
from dummyarm.arm.path import GraspPath
from dummyarm.arm.truth import Truth
from dummyarm.dummy.calibration import Calibration
from dummyarm.errors import DummyarmError
from dummyarm.session import calibration as capture_calibration
from dummyarm.session import meta as metafile
from dummyarm.session import msgs
from dummyarm.session.align import poses_at, values_at
from dummyarm.session.layout import MCAP_NAME, META_NAME, TRUTH_NAME
from dummyarm.session.mcapread import McapContents, read

Q1_JOINT = "shoulder_flexion"  # q_h1 of the paper
Q2_JOINT = "elbow_flexion"  # q_h2


@dataclass(frozen=True)
class DummyStream:
    t_ns: np.ndarray  # (N,) int64 sample instants, host clock
    t_host_ns: np.ndarray  # (N,) int64 receive times
    angles_rad: np.ndarray  # (N, 6) calibrated joint angles
    names: list[str]

    def joint(self, name: str) -> np.ndarray:
        try:
            return self.angles_rad[:, self.names.index(name)]
        except ValueError:
            raise DummyarmError(
                f"the session's dummy has no joint {name!r} ({', '.join(self.names)})"
            ) from None


@dataclass(frozen=True)
class RobotPoses:
    t_ns: np.ndarray  # (M,) int64 pose instants, host clock
    t_host_ns: np.ndarray  # (M,) receive times
    position_m: np.ndarray  # (M, 3) TCP in the robot base frame
    quaternion_wxyz: np.ndarray  # (M, 4)


@dataclass(frozen=True)
class GraspPoses:
    """/grasp/pose as recorded: the grasp point in S (mm) and the TCP's orientation in S."""

    t_ns: np.ndarray  # (K,) int64 pose instants, host clock
    x_mm: np.ndarray  # (K,)
    z_mm: np.ndarray  # (K,)
    quaternion_s_wxyz: np.ndarray  # (K, 4)


@dataclass(frozen=True)
class Session:
    path: Path
    meta: dict[str, Any]
    dummy: DummyStream | None
    robot: RobotPoses | None
    grasp: GraspPoses | None
    raw: dict[str, list[tuple[int, bytes]]]  # source -> (t_host_ns, bytes) in file order
    frame: SagittalFrame | None
    grasp_time_ns: int | None
    complete: bool  # the MCAP has its footer
    problem: str | None  # why reading stopped early (a crash cut the last chunk)
    damage: tuple[str, ...] = ()  # what of the MCAP was lost or ignored (`McapContents.damage`)

    @property
    def host_to_unix_ns(self) -> int:
        return int(self.meta["host_to_unix_ns"])

    def robot_at(self, t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The TCP pose at host times `t_ns` (e.g. the dummy's): position, quaternion, valid."""
        if self.robot is None:
            raise DummyarmError(f"{self.path}: the session has no robot poses ({msgs.TCP_TOPIC})")
        return poses_at(t_ns, self.robot.t_ns, self.robot.position_m, self.robot.quaternion_wxyz)

    def dummy_at(self, t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The dummy's joint angles (M, 6) at host times `t_ns` (e.g. the robot's), and valid."""
        if self.dummy is None:
            raise DummyarmError(f"{self.path}: the session has no dummy joint states ({msgs.JOINTS_TOPIC})")
        return values_at(t_ns, self.dummy.t_ns, self.dummy.angles_rad)

    @property
    def calibration(self) -> Calibration:
        """The table the capture applied (kept in meta.json)."""
        if self.meta.get("dummy") is None:
            raise DummyarmError(f"{self.path}: the session recorded no dummy, so it has no calibration")
        return capture_calibration.from_json(self.meta["dummy"]["calibration"])


def _check_dir(path: Path) -> None:
    if not path.is_dir():
        raise DummyarmError(
            f"{path} is not a directory; expected a session directory from `dummyarm capture`"
        )
    if not (path / MCAP_NAME).is_file() or not (path / META_NAME).is_file():
        raise DummyarmError(
            f"{path} is not a capture session: it needs {MCAP_NAME} and {META_NAME} "
            "(written by `dummyarm capture` or `dummyarm twin run`)"
        )


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _dummy(contents: McapContents, offset_ns: int) -> DummyStream | None:
    rows = contents.topics.get(msgs.JOINTS_TOPIC)
    if not rows:
        return None
    names = list(rows[0][1].name)
    return DummyStream(
        np.array([_stamp_ns(m.header) - offset_ns for _, m in rows], np.int64),
        np.array([t - offset_ns for t, _ in rows], np.int64),
        np.array([m.position for _, m in rows], float).reshape(len(rows), len(names)),
        names,
    )


def _robot(contents: McapContents, offset_ns: int) -> RobotPoses | None:
    rows = contents.topics.get(msgs.TCP_TOPIC)
    if not rows:
        return None
    pose = [m.pose for _, m in rows]
    return RobotPoses(
        np.array([_stamp_ns(m.header) - offset_ns for _, m in rows], np.int64),
        np.array([t - offset_ns for t, _ in rows], np.int64),
        np.array([(p.position.x, p.position.y, p.position.z) for p in pose], float),
        np.array([(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z) for p in pose], float),
    )


def _grasp(contents: McapContents, offset_ns: int) -> GraspPoses | None:
    rows = contents.topics.get(msgs.GRASP_TOPIC)
    if not rows:
        return None
    pose = [m.pose for _, m in rows]
    return GraspPoses(
        np.array([_stamp_ns(m.header) - offset_ns for _, m in rows], np.int64),
        np.array([p.position.x for p in pose], float) * 1e3,
        np.array([p.position.z for p in pose], float) * 1e3,
        np.array([(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z) for p in pose], float),
    )


def load(path: str | Path) -> Session:
    """Read a session directory. A file a crash cut short loads up to its last complete chunk
    when meta.json agrees the session did not end cleanly; otherwise truncation is an error.
    A damaged chunk inside the file costs that chunk only, and bytes after its end are ignored:
    both are listed in `Session.damage`."""
    p = Path(path)
    _check_dir(p)
    meta = metafile.read(p / META_NAME)
    offset_ns = meta["host_to_unix_ns"]  # checked by metafile.read, as every field used here
    contents = read(p / MCAP_NAME)
    if not contents.complete and meta.get("ended_cleanly"):
        raise DummyarmError(
            f"{p / MCAP_NAME} is truncated ({contents.problem}) although meta.json says the session "
            "ended cleanly: the file was damaged after capture; restore it from a copy"
        )
    raw: dict[str, list[tuple[int, bytes]]] = {}
    for source, topic in msgs.RAW_TOPICS.items():
        rows = contents.topics.get(topic, [])
        if rows:
            raw[source] = [(t - offset_ns, bytes(m.data)) for t, m in rows]
    dummy = _dummy(contents, offset_ns)
    robot = _robot(contents, offset_ns)
    frame, grasp_ns = None, None
    sag = meta.get("sagittal")
    if sag:
        frame, grasp_ns = SagittalFrame.from_json(sag), int(sag["grasp_time_host_ns"])
    elif robot is not None:  # killed before the first meta refresh after the grasp
        axis = tuple(meta.get("forearm_axis", (1.0, 0.0, 0.0)))
        frame = frame_at_grasp(robot.position_m[0], robot.quaternion_wxyz[0], axis)
        grasp_ns = int(robot.t_ns[0])
    grasp = _grasp(contents, offset_ns)
    return Session(
        p,
        meta,
        dummy,
        robot,
        grasp,
        raw,
        frame,
        grasp_ns,
        contents.complete,
        contents.problem,
        tuple(contents.damage()),
    )


def consistency_warning(meta: dict[str, Any]) -> str | None:
    """One line for a session that is complete but not consistent end to end (samples
    quarantined, a device clock that jumped), or that did not end cleanly; None if it did."""
    if meta.get("ended_cleanly"):
        return None
    problems = meta.get("problems") or ["it did not finish (killed, or still running)"]
    return f"warning: this session did not end cleanly: {'; '.join(problems)}"


def warn_if_inconsistent(session: Session) -> None:
    """Say on stderr when `session` is not complete and consistent (for `estimate`)."""
    warning = consistency_warning(session.meta)
    if warning:
        print(warning, file=sys.stderr)


def grasp_path_of(session: Session) -> GraspPath:
    """The grasp path (t s, x mm, z mm, psi rad) in S that capture recorded as /grasp/pose."""
    if session.grasp is None or session.frame is None:
        link = (session.meta.get("robot") or {}).get("config", {}).get("link")
        hint = (
            f"the {link} link was open but no pose was recorded: check the robot was sending "
            "(meta.json counts and events say what arrived)"
            if link
            else "capture with --fri or --can"
        )
        topic = msgs.TCP_TOPIC if session.robot is None else msgs.GRASP_TOPIC
        what = f"{'robot' if session.robot is None else 'grasp'} poses ({topic})"
        raise DummyarmError(f"{session.path}: the session has no {what}, so no grasp path; {hint}")
    g = session.grasp
    psi_rad = psi_in_plane(session.frame.forearm_axis, g.quaternion_s_wxyz)
    try:
        return GraspPath((g.t_ns - session.grasp_time_ns) * 1e-9, g.x_mm, g.z_mm, psi_rad)
    except DummyarmError as e:
        raise DummyarmError(f"{session.path}: {e}") from None


def load_grasp_path(path: str | Path) -> GraspPath:
    """The grasp path of session directory `path` (for a command that needs nothing else of it)."""
    return grasp_path_of(load(path))


def read_truth(path: str | Path) -> dict[str, Any] | None:
    """truth.json as written by the twin (None when there is none); lengths and shoulder in S, mm."""
    p = Path(path) / TRUTH_NAME
    if not p.is_file():
        return None
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
        for key in ("l1_mm", "l2_mm", "shoulder_x_mm", "shoulder_z_mm"):
            float(doc[key])
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise DummyarmError(f"{p} is not a valid truth file ({type(e).__name__}: {e})") from None
    return doc


def truth_of(session: Session) -> Truth | None:
    """Ground truth of a session: truth.json's lengths and shoulder, with the dummy's own sensor
    angles q_h1 (shoulder_flexion) and q_h2 (elbow_flexion) at the grasp path's times.

    None without truth.json, and for a session that recorded no dummy (`identify` without
    `--serial`): the dummy's sensors are the ground truth, so such a session has none. The
    angles are interpolated linearly between the dummy's samples; a path time outside the
    dummy's span (at most a sample period at either end) takes the nearest sample.
    """
    doc = read_truth(session.path)
    if doc is None or session.dummy is None:
        return None
    grasp_path_of(session)  # a session without a grasp path has no truth on it: say why
    t_ns = session.grasp.t_ns.astype(float)
    dummy_t = session.dummy.t_ns.astype(float)
    return Truth(
        float(doc["l1_mm"]),
        float(doc["l2_mm"]),
        float(doc["shoulder_x_mm"]),
        float(doc["shoulder_z_mm"]),
        np.interp(t_ns, dummy_t, session.dummy.joint(Q1_JOINT)),
        np.interp(t_ns, dummy_t, session.dummy.joint(Q2_JOINT)),
    )


def load_truth(path: str | Path) -> Truth | None:
    """`truth_of` the session directory `path`."""
    return truth_of(load(path))
