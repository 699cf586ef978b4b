"""The frame of S: set at the grasp from the TCP pose, then every robot pose put in it.

S is fixed at the first robot pose at or after `grasp_time_ns` (None: the first pose). Grasp
poses are computed in batches at each flush, one vectorised call for all poses since the last.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from dummyarm.arm.frame import SagittalFrame, frame_at_grasp, grasp_poses
from dummyarm.capture.writer import SessionWriter
from dummyarm.errors import DummyarmError
from dummyarm.robot.stream import RobotSample


class FrameOfS:
    """Sets S once, and writes the grasp path in S for the poses it is given."""

    def __init__(
        self, writer: SessionWriter, forearm_axis: tuple[float, float, float], grasp_time_ns: int | None
    ):
        self.writer, self.forearm_axis, self.grasp_time_ns = writer, forearm_axis, grasp_time_ns
        self.frame: SagittalFrame | None = None
        self.set_at_ns: int | None = None
        self._pending: list[tuple[int, int, np.ndarray, np.ndarray]] = []

    def pose(self, s: RobotSample, t_ns: int) -> str | None:
        """One accepted robot pose at stamp `t_ns`; returns why S could not be set there, if so."""
        problem = None
        if self.frame is None and (self.grasp_time_ns is None or t_ns >= self.grasp_time_ns):
            problem = self._set(s, t_ns)
        if self.frame is not None:
            self._pending.append((t_ns, s.t_host_ns, s.position_m, s.quaternion_wxyz))
        return problem

    def _set(self, s: RobotSample, t_ns: int) -> str | None:
        try:
            self.frame = frame_at_grasp(s.position_m, s.quaternion_wxyz, self.forearm_axis)
        except DummyarmError as e:
            return f"no sagittal frame at this pose yet: {e}"
        self.set_at_ns = t_ns
        q = Rotation.from_matrix(self.frame.rotation.T).as_quat(scalar_first=True)  # S's axes in the base
        self.writer.sagittal(t_ns, s.t_host_ns, self.frame, q)
        return None

    def flush(self) -> None:
        """Grasp poses in S for the robot poses since the last flush, in one batch."""
        pending, self._pending = self._pending, []
        if not pending or self.frame is None:
            return
        position = np.array([p[2] for p in pending])
        quat = np.array([p[3] for p in pending])
        x_mm, z_mm, psi_rad, q_s = grasp_poses(self.frame, position, quat)
        self.writer.grasp([p[0] for p in pending], [p[1] for p in pending], x_mm, z_mm, psi_rad, q_s)

    def to_json(self) -> dict | None:
        return None if self.frame is None else {**self.frame.to_json(), "grasp_time_host_ns": self.set_at_ns}
