"""The session's files: session.mcap (the record), session.rrd and a live view, meta.json.

Every write goes through here, and every way a write can fail is an OSError out of here: the
capture loop has one place that turns it into the end of the capture (`record`).
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

import numpy as np

from dummyarm import params as hw
from dummyarm.arm.frame import SagittalFrame
from dummyarm.capture.live import LiveViewer
from dummyarm.capture.view import SessionView, SharedRecording
from dummyarm.errors import DummyarmError
from dummyarm.session import meta as metafile
from dummyarm.session import msgs
from dummyarm.session.layout import MCAP_NAME, META_NAME, RRD_NAME
from dummyarm.session.mcapfile import McapSessionWriter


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
    ) -> None:
        self.out_dir, self.host_to_unix_ns = out_dir, host_to_unix_ns
        # First: a disk without room for the session's last word refuses it before any file exists.
        self.metafile = metafile.ReservedMeta(out_dir / META_NAME)
        try:
            self.mcap = McapSessionWriter(out_dir / MCAP_NAME, host_to_unix_ns)
        except BaseException:
            self.metafile.release()
            raise
        self.view: SessionView | None = None
        if shared is not None:  # one recording with another of the session (identify's)
            view, session_id, started_host_ns = shared.live, shared.recording_id, shared.t0_host_ns
        if write_rrd or view:
            path = out_dir / RRD_NAME if write_rrd else None
            try:
                self.view = SessionView(path, params, session_id, view, shared and shared.blueprint)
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
        if self.view is not None:
            self.view.dummy(t_ns, angles, counts10)

    def tcp(self, t_ns: int, t_recv_ns: int, position_m: np.ndarray, quat_wxyz: np.ndarray) -> None:
        unix = t_ns + self.host_to_unix_ns
        message = msgs.pose_stamped(unix, msgs.BASE_FRAME, position_m, quat_wxyz)
        self.mcap.write(msgs.TCP_TOPIC, msgs.POSE_STAMPED[0], message, t_recv_ns)
        if self.view is not None:
            self.view.robot(t_ns, position_m)

    def sagittal(self, t_ns: int, t_recv_ns: int, frame: SagittalFrame, quat_wxyz: np.ndarray) -> None:
        message = msgs.tf_static(
            t_ns + self.host_to_unix_ns, msgs.BASE_FRAME, msgs.SAGITTAL_FRAME, frame.origin_m, quat_wxyz
        )
        self.mcap.write(msgs.TF_STATIC_TOPIC, msgs.TF_MESSAGE[0], message, t_recv_ns)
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

    def flush(self) -> None:
        self.mcap.flush()
        if self.view is not None:
            self.view.flush()

    def meta(self, doc: dict[str, Any], *, last: bool = False) -> None:
        """Write meta.json; the `last` write may use the room kept for it (`meta.ReservedMeta`)."""
        self.metafile.write(doc, last=last)

    def close(self, session_id: str) -> None:
        self.mcap.close({"session_id": session_id, "host_to_unix_ns": str(self.host_to_unix_ns)})
        self.close_view()

    def abandon(self) -> None:
        self.mcap.abandon()
        self.close_view()

    def close_view(self) -> None:
        if self.view is not None:
            with contextlib.suppress(Exception):  # the rrd is a view; the MCAP is the record
                self.view.close()
            self.view = None
