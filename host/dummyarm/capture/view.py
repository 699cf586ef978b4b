"""session.rrd: the rerun recording of a session, and the optional live viewer.

Samples are buffered and sent in columns (`send_columns`) at each flush, so logging costs a few
calls per flush rather than one per sample at 1 kHz. Entities:

- `robot/tcp`: the TCP path in the robot base frame (m); `robot/sagittal`: the S frame's axes.
- `dummy/skeleton`: the dummy's arm from its sensors (mm, `capture.skeleton`).
- `s/true_arm`: the dummy's arm in S by its own joints, from the grasp (eq. 30; mm).
- `joints` (deg) and `counts` (10-bit ADC counts), one series per joint, and `grasp` (x_mm, z_mm,
  psi_deg): time series on the `time` timeline (s since the session started, host clock).
"""

from __future__ import annotations

import os
from collections import defaultdict
from dataclasses import dataclass
from datetime import timedelta

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from dummyarm.arm.frame import SagittalFrame
from dummyarm.capture.live import LiveViewer
from dummyarm.capture.skeleton import skeleton_mm
from dummyarm.params import HardwareParams

TIMELINE = "time"
APP_ID = "dummyarm"
# The rows logged one at a time (static entities, events) are gathered for up to 0.25 s; the
# samples go in columns at each flush anyway. Fewer, larger chunks are what lets a software-
# rendered viewer keep up (one chunk per row had left it minutes behind).
BATCHER = rr.ChunkBatcherConfig(flush_tick=timedelta(seconds=0.25), flush_num_rows=4096)
TRUE_ARM_COLOR = (40, 170, 80)  # green: the dummy's own joints, the truth
TRUE_ARM = "s/true_arm"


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
                rrb.Spatial3DView(name="The dummy's arm in S, from the grasp (mm)", origin="/s"),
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


@dataclass(frozen=True)
class SharedRecording:
    """What another recording of the same session takes from the first (identify.rrd's for
    session.rrd): its recording id, its time zero, its blueprint and its live viewer."""

    recording_id: str
    t0_host_ns: int
    blueprint: rrb.Blueprint
    live: LiveViewer | None
    # the entities of session.rrd the live view's layout shows (None: all): only those go live
    live_entities: tuple[str, ...] | None = None


def open_recording(
    path: str | os.PathLike[str] | None,
    live: LiveViewer | str | None,
    bp: rrb.Blueprint,
    recording_id: str | None = None,
) -> rr.RecordingStream:
    """A rerun recording to `path` (.rrd, or none) and, with `live`, to the command's live viewer;
    `bp` is sent to every sink. Every recording of a session has the application id APP_ID and
    the session's recording id, so the viewer shows them as one recording on shared timelines.

    rerun's FileSink raises RuntimeError for a path it cannot write; callers turn that into
    their own message.
    """
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id, batcher_config=BATCHER)
    sinks: list = [] if path is None else [rr.FileSink(str(path))]
    if live is not None:
        sinks.append((LiveViewer(live) if isinstance(live, str) else live).sink())
    if sinks:
        # No default_blueprint here: if a sink fails (an unwritable path), rerun would keep
        # that blueprint in its memory sink and warn about dropping it at exit.
        rec.set_sinks(*sinks)
    rec.send_blueprint(bp)  # the default and active blueprint, to every sink
    return rec


class SessionView:
    """Buffers a session's samples and sends them to session.rrd (and a live viewer) on flush.

    With `live_entities`, the live viewer gets only those entities, over a stream of its own with
    the same recording id: a software-rendered page that ingests every signal at 100 Hz falls
    minutes behind (tests/bench/live_view_bench.py), and a layout that does not show them gains
    nothing from them; of the true arm, which that layout draws at the time cursor only, it gets
    the last row of each flush (one small message where 50 rows were). session.rrd still gets
    everything."""

    def __init__(
        self,
        path: str | os.PathLike[str] | None,
        params: HardwareParams,
        recording_id: str,
        view: LiveViewer | str | None = None,
        bp: rrb.Blueprint | None = None,
        live_entities: tuple[str, ...] | None = None,
    ) -> None:
        self.params = params
        self.joint_names = [j.name for j in params.joints]
        bp = bp or blueprint()
        # (stream, the entities it gets; None: all)
        self._streams: list[tuple[rr.RecordingStream, frozenset[str] | None]] = []
        self._live = view if isinstance(view, LiveViewer) else None  # the last stream, if any, is its
        if live_entities is None or view is None:
            self._streams.append((open_recording(path, view, bp, recording_id), None))
        else:
            if path is not None:
                self._streams.append((open_recording(path, None, bp, recording_id), None))
            self._streams.append((open_recording(None, view, bp, recording_id), frozenset(live_entities)))
        for origin in ("robot", "dummy", "s"):
            self._log(origin, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._log(TRUE_ARM, rr.LineStrips3D.from_fields(colors=[TRUE_ARM_COLOR], radii=[4.0]), static=True)
        # one entity per signal, its channels as named series: a few chunks per flush
        self._log("joints", rr.SeriesLines(names=self.joint_names), static=True)
        self._log("counts", rr.SeriesLines(names=self.joint_names), static=True)
        self._log("grasp", rr.SeriesLines(names=["x_mm", "z_mm", "psi_deg"]), static=True)
        index = {name: i for i, name in enumerate(self.joint_names)}
        self._q1, self._q2 = index["shoulder_flexion"], index["elbow_flexion"]
        self._t0_ns: int | None = None
        self._buf: dict[str, list] = defaultdict(list)
        self._grasp_tail: np.ndarray = np.empty((0, 3))  # (t, x, z) of the last grasp points

    def _log(self, entity: str, what: object, static: bool = False) -> None:
        for rec, entities in self._streams:
            if entities is None or entity in entities:
                rec.log(entity, what, static=static)  # type: ignore[arg-type]

    def _send(
        self, entity: str, times: list[rr.TimeColumn], columns: object, latest: tuple | None = None
    ) -> None:
        """To every stream that gets `entity`; a live-only stream gets `latest` (times, columns)
        instead where given: the last row of an entity its layout draws at the cursor only."""
        for rec, entities in self._streams:
            if entities is None:
                rec.send_columns(entity, times, columns)  # type: ignore[arg-type]
            elif entity in entities:
                rec.send_columns(entity, *(latest or (times, columns)))  # type: ignore[arg-type]

    def _t(self, t_ns: int) -> float:
        if self._t0_ns is None:
            self._t0_ns = t_ns
        return (t_ns - self._t0_ns) * 1e-9

    def start_at(self, t0_ns: int) -> None:
        """Put the timeline's zero at t0_ns (the session start)."""
        self._t0_ns = t0_ns

    def _true_arm(self, t: np.ndarray, q: np.ndarray, grasp_txz: np.ndarray) -> None:
        """The dummy's arm in S by its own joints (eq. 30) from the grasp, at the dummy's times
        within the robot's span (never extrapolated): what the estimate should find."""
        g = np.vstack([self._grasp_tail, grasp_txz])
        self._grasp_tail = g[-2:]
        inside = (t >= g[0, 0]) & (t <= g[-1, 0]) if len(g) > 1 else np.zeros(len(t), bool)
        if not inside.any():
            return
        t, q = t[inside], q[inside]
        ring = np.column_stack([np.interp(t, g[:, 0], g[:, 1]), np.interp(t, g[:, 0], g[:, 2])])
        q1, psi = q[:, self._q1], q[:, self._q1] + q[:, self._q2]
        elbow = ring - self.params.l2_mm * np.column_stack([np.cos(psi), np.sin(psi)])
        shoulder = elbow - self.params.l1_mm * np.column_stack([np.cos(q1), np.sin(q1)])
        xz = np.stack([shoulder, elbow, ring], axis=1)  # (N, 3 points, x z)
        strips = np.stack([xz[..., 0], np.zeros(xz.shape[:2]), xz[..., 1]], axis=-1)
        times = [rr.TimeColumn(TIMELINE, duration=t)]
        latest = [rr.TimeColumn(TIMELINE, duration=t[-1:])], rr.LineStrips3D.columns(strips=list(strips[-1:]))
        self._send(TRUE_ARM, times, rr.LineStrips3D.columns(strips=list(strips)), latest)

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
        self._log(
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
            self._send("joints", times, rr.Scalars.columns(scalars=np.degrees(q)))
            self._send("counts", times, rr.Scalars.columns(scalars=counts))
            strips = skeleton_mm(self.params, q)
            self._send("dummy/skeleton", times, rr.LineStrips3D.columns(strips=list(strips)))
        if b["robot_t"]:
            times = [rr.TimeColumn(TIMELINE, duration=np.asarray(b["robot_t"]))]
            self._send("robot/tcp", times, rr.Points3D.columns(positions=np.asarray(b["robot_p"])))
        if b["grasp_t"]:
            times = [rr.TimeColumn(TIMELINE, duration=np.asarray(b["grasp_t"]))]
            self._send("grasp", times, rr.Scalars.columns(scalars=np.asarray(b["grasp_xzpsi"])))
        if b["dummy_t"]:
            g = np.column_stack([b["grasp_t"], np.asarray(b["grasp_xzpsi"]).reshape(-1, 3)[:, :2]])
            self._true_arm(np.asarray(b["dummy_t"]), np.asarray(b["dummy_q"]), g)

    def close(self) -> None:
        """Flush and disconnect every stream; the live one stays for the viewer's `hold` when it keeps it."""
        self.flush()
        for k, (rec, _) in enumerate(self._streams):
            rec.flush()
            if k == len(self._streams) - 1 and self._live is not None and self._live.keep(rec):
                continue
            rec.disconnect()
