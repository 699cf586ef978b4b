"""The session's files: session.mcap (the record), session.rrd and a live view, meta.json.

Every write goes through here, and every way a write can fail is an OSError out of here: the
capture loop has one place that turns it into the end of the capture (`record`).
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dummyarm import params as hw
from dummyarm.arm.frame import SagittalFrame
from dummyarm.capture.lab_topics import Annotation, LabTopics
from dummyarm.errors import DummyarmError
from dummyarm.robot.kinematics import TcpTransform
from dummyarm.robot.stream import RobotSample
from dummyarm.session import meta as metafile
from dummyarm.session import msgs, rosbag
from dummyarm.session.layout import MCAP_NAME, META_NAME, RRD_NAME
from dummyarm.session.mcapfile import McapSessionWriter

if TYPE_CHECKING:  # rerun is imported only by a session that draws (a second of every start else)
    from dummyarm.capture.live import LiveViewer
    from dummyarm.capture.view import SessionView, SharedRecording


class SessionWriter:
    """Stamps (host ns) in, messages on the session's topics out (header stamps on the UNIX epoch)."""

    def __init__(
        self,
        out_dir: Path,
        host_to_unix_ns: int,
        started_host_ns: int,
        params: hw.HardwareParams,
        session_id: str,
        write_rrd: bool,
        view: LiveViewer | str | None,
        shared: SharedRecording | None = None,
        has_dummy: bool = True,
        robot_model: str | None = None,
        tcp: TcpTransform | None = None,
        lsl: Any = None,
    ) -> None:
        self.out_dir, self.host_to_unix_ns = out_dir, host_to_unix_ns
        # First: a disk without room for the session's last word refuses it before any file exists.
        self.metafile = metafile.ReservedMeta(out_dir / META_NAME)
        try:
            self.mcap = McapSessionWriter(out_dir / MCAP_NAME, host_to_unix_ns)
        except BaseException:
            self.metafile.release()
            raise
        self.lab = LabTopics(self.mcap, params, has_dummy, robot_model, tcp)
        self.lab.start(started_host_ns)
        self.lsl = lsl  # dummyarm.capture.lsl.LslOutlets, or None
        self.view: SessionView | None = None
        live_entities = None
        if shared is not None:  # one recording with another of the session (identify's)
            view, session_id, started_host_ns = shared.live, shared.recording_id, shared.t0_host_ns
            live_entities = shared.live_entities
        if write_rrd or view:
            from dummyarm.capture.view import SessionView

            path = out_dir / RRD_NAME if write_rrd else None
            try:
                layout = shared and shared.blueprint
                self.view = SessionView(path, params, session_id, view, layout, live_entities)
            except Exception as e:  # rerun's own errors (a port in use), or ours
                self.mcap.abandon()
                self.mcap.path.unlink(missing_ok=True)  # nothing recorded yet: leave no empty file
                self.metafile.release()
                if isinstance(e, DummyarmError):
                    raise
                what = "recording" if view is None else "recording or the live viewer"
                raise DummyarmError(f"cannot start the rerun {what}: {e}") from e
            self.view.start_at(started_host_ns)

    def raw(self, source: str, data: bytes, t_recv_ns: int) -> None:
        self.mcap.raw(source, data, t_recv_ns)

    def joints(
        self, t_ns: int, t_recv_ns: int, names: list[str], angles: np.ndarray, counts10: np.ndarray
    ) -> None:
        unix = t_ns + self.host_to_unix_ns
        self.mcap.write(
            msgs.JOINTS_TOPIC, msgs.JOINT_STATE[0], msgs.joint_state(unix, names, angles.tolist()), t_recv_ns
        )
        self.lab.dummy(t_ns, t_recv_ns, names, angles)
        if self.lsl is not None:
            self.lsl.dummy(t_ns, angles)
        if self.view is not None:
            self.view.dummy(t_ns, angles, counts10)

    def robot(self, t_ns: int, s: RobotSample) -> None:
        unix = t_ns + self.host_to_unix_ns
        message = msgs.pose_stamped(unix, msgs.BASE_FRAME, s.position_m, s.quaternion_wxyz)
        self.mcap.write(msgs.TCP_TOPIC, msgs.POSE_STAMPED[0], message, s.t_host_ns)
        self.lab.robot(t_ns, s)
        if self.lsl is not None:
            self.lsl.robot(t_ns, s.position_m, s.quaternion_wxyz)
        if self.view is not None:
            self.view.robot(t_ns, s.position_m)

    def sagittal(self, t_ns: int, t_recv_ns: int, frame: SagittalFrame, quat_wxyz: np.ndarray) -> None:
        self.lab.sagittal(t_ns, t_recv_ns, frame.origin_m, quat_wxyz)
        if self.view is not None:
            self.view.sagittal(frame)

    def grasp(
        self,
        t_ns: list[int],
        t_recv_ns: list[int],
        x_mm: np.ndarray,
        z_mm: np.ndarray,
        psi_rad: np.ndarray,
        quat_s: np.ndarray,
    ) -> None:
        for i, (t, t_recv) in enumerate(zip(t_ns, t_recv_ns, strict=True)):
            position = [x_mm[i] * 1e-3, 0.0, z_mm[i] * 1e-3]
            message = msgs.pose_stamped(t + self.host_to_unix_ns, msgs.SAGITTAL_FRAME, position, quat_s[i])
            self.mcap.write(msgs.GRASP_TOPIC, msgs.POSE_STAMPED[0], message, t_recv)
        if self.view is not None:
            self.view.grasp(t_ns, x_mm, z_mm, psi_rad)

    def annotate(self, a: Annotation) -> None:
        self.lab.annotate(a)

    def flush(self) -> None:
        self.mcap.flush()
        if self.view is not None:
            self.view.flush()

    def meta(self, doc: dict[str, Any], *, last: bool = False) -> None:
        """Write meta.json; the `last` write may use the room kept for it (`meta.ReservedMeta`).
        metadata.yaml follows it; on the last write a full disk may refuse it, and meta.json, which
        says how the session ended, is what matters then."""
        self.metafile.write(doc, last=last)
        if not last:
            self.bag_metadata(durable=False)  # as meta.json's periodic writes: no fsync in the loop
            return
        with contextlib.suppress(OSError):
            self.bag_metadata()

    def bag_metadata(self, *, durable: bool = True) -> None:
        """metadata.yaml from the messages in the file so far (rosbag2's view of the directory)."""
        m = self.mcap
        if m.first_log_ns is None:  # nothing written yet
            start, duration = m.host_to_unix_ns, 0
        else:
            start, duration = m.first_log_ns, m.last_log_ns - m.first_log_ns
        text = rosbag.metadata_text(MCAP_NAME, m.topic_types, m.topic_counts, start, duration)
        rosbag.write_metadata(self.out_dir, text, durable=durable)

    def close(self, session_id: str) -> None:
        self.mcap.close(
            {
                "session_id": session_id,
                "host_to_unix_ns": str(self.host_to_unix_ns),
                "late_messages": str(self.mcap.late),
                "late_max_ns": str(self.mcap.late_max_ns),
            }
        )
        self.bag_metadata()
        self.close_outlets()

    def abandon(self) -> None:
        self.mcap.abandon()
        with contextlib.suppress(OSError):  # the disk that failed may refuse this too
            self.bag_metadata()
        self.close_outlets()

    def close_outlets(self) -> None:
        self.close_view()
        if self.lsl is not None:
            self.lsl.close()
            self.lsl = None

    def close_view(self) -> None:
        if self.view is not None:
            with contextlib.suppress(Exception):  # the rrd is a view; the MCAP is the record
                self.view.close()
            self.view = None
