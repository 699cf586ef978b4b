"""session.rrd: the rerun recording of a session, and the optional live viewer.

Samples are buffered and sent in columns (`send_columns`) at each flush, so logging costs a few
calls per flush rather than one per sample at 1 kHz. Entities:

- `robot/tcp`: the TCP path in the robot base frame (m); `robot/sagittal`: the S frame's axes.
- `dummy/skeleton`: the dummy's arm from its sensors (mm, `capture.skeleton`).
- `joints/<name>` (deg), `counts/<name>` (10-bit ADC counts), `grasp/{x_mm,z_mm,psi_deg}`:
  time series on the `time` timeline (s since the session started, host clock).
"""

from __future__ import annotations

import os
from collections import defaultdict

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from dummyarm.arm.frame import SagittalFrame
from dummyarm.capture.skeleton import skeleton_mm
from dummyarm.params import HardwareParams

TIMELINE = "time"


def blueprint() -> rrb.Blueprint:
    """Robot path and dummy side by side on top; joints, grasp path and counts below."""
    history = rrb.VisibleTimeRange(
        TIMELINE, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()
    )
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial3DView(
                    name="Robot TCP path (base frame, m)", origin="/robot", time_ranges=history
                ),
                rrb.Spatial3DView(name="Dummy from its sensors (mm)", origin="/dummy"),
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(name="Joint angles (deg)", origin="/joints"),
                rrb.TimeSeriesView(name="Grasp path in S (mm, deg)", origin="/grasp"),
                rrb.TimeSeriesView(name="ADC counts", origin="/counts"),
            ),
            row_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def open_recording(
    app_id: str,
    path: str | os.PathLike[str] | None,
    view: str | None,
    bp: rrb.Blueprint,
    recording_id: str | None = None,
) -> rr.RecordingStream:
    """A rerun recording to `path` (.rrd, or none) and, with `view`, to a viewer it spawns
    ("spawn") or serves over gRPC ("serve"); `bp` is sent to every sink.

    rerun's FileSink raises RuntimeError for a path it cannot write; callers turn that into
    their own message.
    """
    rec = rr.RecordingStream(app_id, recording_id=recording_id)
    sinks: list = [] if path is None else [rr.FileSink(str(path))]
    if view == "spawn":
        rec.spawn(connect=False)
        sinks.append(rr.GrpcSink())
    elif view == "serve":
        sinks.append(rr.GrpcServerSink())
    if sinks:
        # No default_blueprint here: if a sink fails (an unwritable path), rerun would keep
        # that blueprint in its memory sink and warn about dropping it at exit.
        rec.set_sinks(*sinks)
    rec.send_blueprint(bp)  # the default and active blueprint, to every sink
    return rec


class SessionView:
    """Buffers a session's samples and sends them to session.rrd (and a live viewer) on flush."""

    def __init__(
        self,
        path: str | os.PathLike[str] | None,
        params: HardwareParams,
        recording_id: str,
        view: str | None = None,
    ) -> None:
        self.params = params
        self.joint_names = [j.name for j in params.joints]
        self.rec = open_recording("dummyarm", path, view, blueprint(), recording_id)
        self.rec.log("robot", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.rec.log("dummy", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._t0_ns: int | None = None
        self._buf: dict[str, list] = defaultdict(list)

    def _t(self, t_ns: int) -> float:
        if self._t0_ns is None:
            self._t0_ns = t_ns
        return (t_ns - self._t0_ns) * 1e-9

    def start_at(self, t0_ns: int) -> None:
        """Put the timeline's zero at t0_ns (the session start)."""
        self._t0_ns = t0_ns

    def dummy(self, t_ns: int, angles_rad: np.ndarray, counts10: np.ndarray) -> None:
        b = self._buf
        b["dummy_t"].append(self._t(t_ns))
        b["dummy_q"].append(angles_rad)
        b["dummy_c"].append(counts10)

    def robot(self, t_ns: int, position_m: np.ndarray) -> None:
        self._buf["robot_t"].append(self._t(t_ns))
        self._buf["robot_p"].append(position_m)

    def grasp(self, t_ns: list[int], x_mm: np.ndarray, z_mm: np.ndarray, psi_rad: np.ndarray) -> None:
        """A batch of grasp-path points."""
        self._buf["grasp_t"].extend(self._t(t) for t in t_ns)
        self._buf["grasp_xzpsi"].extend(zip(x_mm, z_mm, np.degrees(psi_rad), strict=True))

    def sagittal(self, frame: SagittalFrame) -> None:
        axes = frame.rotation * 0.1  # 10 cm arrows along x̂, ŷ, ẑ of S
        self.rec.log(
            "robot/sagittal",
            rr.Arrows3D(
                origins=np.repeat(frame.origin_m[None], 3, axis=0),
                vectors=axes,
                colors=[(255, 0, 0), (0, 255, 0), (0, 0, 255)],
                labels=["x_S", "y_S", "z_S"],
            ),
            static=True,
        )

    def flush(self) -> None:
        b, self._buf = self._buf, defaultdict(list)
        if b["dummy_t"]:
            times = [rr.TimeColumn(TIMELINE, duration=np.asarray(b["dummy_t"]))]
            q = np.asarray(b["dummy_q"])
            counts = np.asarray(b["dummy_c"])
            for i, name in enumerate(self.joint_names):
                self.rec.send_columns(
                    f"joints/{name}", times, rr.Scalars.columns(scalars=np.degrees(q[:, i]))
                )
                self.rec.send_columns(f"counts/{name}", times, rr.Scalars.columns(scalars=counts[:, i]))
            strips = skeleton_mm(self.params, q)
            self.rec.send_columns("dummy/skeleton", times, rr.LineStrips3D.columns(strips=list(strips)))
        if b["robot_t"]:
            times = [rr.TimeColumn(TIMELINE, duration=np.asarray(b["robot_t"]))]
            self.rec.send_columns("robot/tcp", times, rr.Points3D.columns(positions=np.asarray(b["robot_p"])))
        if b["grasp_t"]:
            times = [rr.TimeColumn(TIMELINE, duration=np.asarray(b["grasp_t"]))]
            g = np.asarray(b["grasp_xzpsi"])
            for i, name in enumerate(("x_mm", "z_mm", "psi_deg")):
                self.rec.send_columns(f"grasp/{name}", times, rr.Scalars.columns(scalars=g[:, i]))

    def close(self) -> None:
        self.flush()
        self.rec.flush()
        self.rec.disconnect()
