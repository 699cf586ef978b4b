"""The safety monitor of Sec. III-D: joint angles per sample and flags for unsafe robot paths.

Given an identified model, each grasp pose (x, z, psi) maps to the arm's joint angles by eq. 29
and to the elbow's position by eq. 30. A sample is flagged when a joint leaves its configured
range of motion or the elbow goes below the surface (into the table or bed) by more than a margin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dummyarm.arm.pose import joint_angles
from dummyarm.errors import DummyarmError
from dummyarm.estimate.result import EstimateResult

Q1_OUT_OF_RANGE = 1
Q2_OUT_OF_RANGE = 2
ELBOW_IN_SURFACE = 4


@dataclass(frozen=True)
class SafetyLimits:
    """Joint ranges (rad, inclusive) and the surface height (mm, in S) with a tolerance."""

    q1_range_rad: tuple[float, float] = (np.deg2rad(-5.0), np.deg2rad(90.0))
    q2_range_rad: tuple[float, float] = (np.deg2rad(-5.0), np.deg2rad(145.0))
    surface_z_mm: float | None = None  # None: the resting elbow's height (the shoulder's z)
    surface_margin_mm: float = 5.0

    def __post_init__(self) -> None:
        for name in ("q1_range_rad", "q2_range_rad"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise DummyarmError(
                    f"safety limits: {name} must be (low, high) with low < high, got {(lo, hi)}"
                )


@dataclass(frozen=True)
class SafetyReport:
    """Per-sample joint angles (rad), elbow (mm) and flags (bit set of the constants above)."""

    q1_rad: np.ndarray
    q2_rad: np.ndarray
    elbow_xz_mm: np.ndarray
    flags: np.ndarray

    def first_unsafe(self) -> int | None:
        """Index of the first flagged sample (where the robot must stop), or None."""
        bad = np.flatnonzero(self.flags)
        return int(bad[0]) if bad.size else None


class SafetyMonitor:
    """Checks grasp poses against the model and limits; `check` one sample live, `check_path` many."""

    def __init__(self, model: EstimateResult, limits: SafetyLimits = SafetyLimits()) -> None:
        if not (
            np.isfinite(model.l2_mm) and np.isfinite(model.shoulder_x_mm) and np.isfinite(model.shoulder_z_mm)
        ):
            raise DummyarmError("safety monitor: the model has no shoulder estimate (l_h1 not determined)")
        self.model = model
        self.limits = limits
        self._shoulder = np.array([model.shoulder_x_mm, model.shoulder_z_mm])
        self._surface = model.shoulder_z_mm if limits.surface_z_mm is None else limits.surface_z_mm

    def check_path(self, x_mm: np.ndarray, z_mm: np.ndarray, psi_rad: np.ndarray) -> SafetyReport:
        """Joint angles and flags for every pose of a (planned or measured) robot path."""
        xz = np.column_stack((np.asarray(x_mm, float), np.asarray(z_mm, float)))
        psi = np.asarray(psi_rad, dtype=float)
        if not (np.isfinite(xz).all() and np.isfinite(psi).all()):
            raise DummyarmError("safety monitor: the robot path contains NaN/inf")
        elbow, q1, q2 = joint_angles(xz, psi, self.model.l2_mm, self._shoulder)
        lim = self.limits
        flags = np.zeros(q1.shape, dtype=np.uint8)
        flags[(q1 < lim.q1_range_rad[0]) | (q1 > lim.q1_range_rad[1])] |= Q1_OUT_OF_RANGE
        flags[(q2 < lim.q2_range_rad[0]) | (q2 > lim.q2_range_rad[1])] |= Q2_OUT_OF_RANGE
        flags[elbow[:, 1] < self._surface - lim.surface_margin_mm] |= ELBOW_IN_SURFACE
        return SafetyReport(q1, q2, elbow, flags)

    def check(self, x_mm: float, z_mm: float, psi_rad: float) -> tuple[float, float, int]:
        """One live sample: (q_h1 rad, q_h2 rad, flags)."""
        r = self.check_path(np.array([x_mm]), np.array([z_mm]), np.array([psi_rad]))
        return float(r.q1_rad[0]), float(r.q2_rad[0]), int(r.flags[0])
