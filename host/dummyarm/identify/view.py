"""identify.rrd and the live view: the grasp path, the estimated arm and l_h1's interval shrinking.

Entities, in the sagittal plane S (mm, x right along the forearm, z up; drawn in 3D with y = 0):
`s/path` the measured grasp path (logged in stretches, shown with its history), `s/arm`
shoulder-elbow-grasp of each estimate (the earlier ones stay visible: the arm converging),
`estimate/l1_mm` with `estimate/l1_low_mm` and `estimate/l1_high_mm` (95 %), `estimate/l2_mm`, on
the `lift` timeline (s since the lift began, robot clock).
"""

from __future__ import annotations

import os

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from dummyarm.arm.frame import SagittalFrame
from dummyarm.capture.view import open_recording
from dummyarm.identify.online import Snapshot

TIMELINE = "lift"
FLUSH_SAMPLES = 50


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                name="Grasp path and the estimated arms so far, in S (mm)",
                origin="/s",
                time_ranges=rrb.VisibleTimeRange(
                    TIMELINE,
                    start=rrb.TimeRangeBoundary.infinite(),
                    end=rrb.TimeRangeBoundary.cursor_relative(),
                ),
            ),
            rrb.TimeSeriesView(name="l_h1 and its 95 % interval, l_h2 (mm)", origin="/estimate"),
        ),
        collapse_panels=True,
    )


class IdentifyView:
    def __init__(self, path: str | os.PathLike[str] | None, view: str | None = None) -> None:
        self.rec = open_recording("dummyarm-identify", path, view, blueprint())
        self.rec.log("s", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._points: list[tuple[float, float]] = []
        self._pending = 0

    def sample(self, t_s: float, x_mm: float, z_mm: float, phase: str) -> None:
        self._points.append((x_mm, z_mm))
        self._pending += 1
        if self._pending < FLUSH_SAMPLES:
            return
        self._pending = 0
        self.rec.set_time(TIMELINE, duration=t_s)
        # only the new stretch (joined to the last one): the view shows the whole history
        xz = np.asarray(self._points)
        self._points = self._points[-1:]
        self.rec.log("s/path", rr.LineStrips3D([np.column_stack((xz[:, 0], np.zeros(len(xz)), xz[:, 1]))]))
        self.rec.log("s/phase", rr.TextLog(phase))

    def estimate(self, snap: Snapshot, frame: SagittalFrame, target_mm: float) -> None:
        self.rec.set_time(TIMELINE, duration=snap.t_s)
        arm = np.array([snap.shoulder_xz_mm, snap.elbow_xz_mm, snap.grasp_xz_mm])
        if np.all(np.isfinite(arm)) and np.max(np.abs(arm)) < 5000:
            self.rec.log("s/arm", rr.LineStrips3D([np.column_stack((arm[:, 0], np.zeros(3), arm[:, 1]))]))
        if np.isfinite(snap.l1_halfwidth_mm) and snap.l1_halfwidth_mm < 200:
            self.rec.log("estimate/l1_mm", rr.Scalars(snap.l1_mm))
            self.rec.log("estimate/l1_low_mm", rr.Scalars(snap.l1_mm - snap.l1_halfwidth_mm))
            self.rec.log("estimate/l1_high_mm", rr.Scalars(snap.l1_mm + snap.l1_halfwidth_mm))
        if np.isfinite(snap.l2_mm):
            self.rec.log("estimate/l2_mm", rr.Scalars(snap.l2_mm))

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()
