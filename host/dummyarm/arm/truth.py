"""The arm's ground truth from the dummy's joint sensors, on the grasp path's time base."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dummyarm.errors import DummyarmError


@dataclass(frozen=True)
class Truth:
    """Ground truth from the dummy's sensors: lengths, shoulder, q_h1(t), q_h2(t) on the path's time base."""

    l1_mm: float
    l2_mm: float
    shoulder_x_mm: float
    shoulder_z_mm: float
    q1_rad: np.ndarray
    q2_rad: np.ndarray

    def __post_init__(self) -> None:
        q1 = np.asarray(self.q1_rad, dtype=float)
        q2 = np.asarray(self.q2_rad, dtype=float)
        if q1.shape != q2.shape or q1.ndim != 1:
            raise DummyarmError(f"truth: q1 and q2 must be 1-D of equal length, got {q1.shape}, {q2.shape}")
        if not (np.isfinite(q1).all() and np.isfinite(q2).all()):
            raise DummyarmError("truth: joint angles contain NaN/inf")
        object.__setattr__(self, "q1_rad", q1)
        object.__setattr__(self, "q2_rad", q2)

    @property
    def elbow_xz_mm(self) -> np.ndarray:
        """True elbow over time by eq. 30 from the sensed q_h1."""
        return np.column_stack(
            (
                self.shoulder_x_mm + self.l1_mm * np.cos(self.q1_rad),
                self.shoulder_z_mm + self.l1_mm * np.sin(self.q1_rad),
            )
        )
