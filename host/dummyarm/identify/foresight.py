"""The fit's l_h1 and shoulder intervals foreseen for a planned stretch: the path so far plus it.

What the stop waits for in phase B is the fit's l_h1 half-width and shoulder radius. At the
default slip budget those are mostly the slip's consider share (`estimate.faults`), not the
noise's: on the twin the residuals' spread is 0.02 mm, and the worst shape is a slip that grows
with the humerus's rise, which the fit absorbs into the shoulder when the forearm keeps its angle
to the humerus. How much it absorbs depends on the path: the same 8 deg of rise left the shoulder
at 3.9 mm after a lift whose forearm turned faster than the humerus in its first degrees, and at
8 mm after one that turned with it (docs/identify.md, "Planning against the slip"). So the
planner judges a stretch by the estimator's own consider analysis on the measured path so far
with the stretch's grasp points appended, at the current estimate.

The measured path is kept one sample in `DECIMATE`: the consider shifts of the smooth shapes do
not depend on the sampling, and the noise's covariance is scaled back to the full rate.
"""

from __future__ import annotations

import math

import numpy as np
from dummyarm.estimate.faults import Z95, slip_covariance, slip_shifts
from dummyarm.estimate.flags import shoulder_radius_mm
from dummyarm.estimate.joint import MODEL_FLOOR_MM
from dummyarm.estimate.model import jacobian, residuals

DECIMATE = 10  # one measured sample in this many (10 Hz of the FRI's 100 Hz)


class Foresight:
    """Feed every measured sample with `add`; `ratio` foresees the intervals against their targets."""

    def __init__(self, grasp_slip_mm: float, l1_target_mm: float, shoulder_target_mm: float) -> None:
        self.slip_mm = grasp_slip_mm
        self.l1_target_mm, self.shoulder_target_mm = l1_target_mm, shoulder_target_mm
        self._xz: list[tuple[float, float]] = []
        self._psi: list[float] = []
        self._seen = 0

    def add(self, xz_mm: np.ndarray, psi_rad: float) -> None:
        if self._seen % DECIMATE == 0:
            self._xz.append((float(xz_mm[0]), float(xz_mm[1])))
            self._psi.append(float(psi_rad))
        self._seen += 1

    def widths(
        self, theta: np.ndarray, planned_xz_mm: np.ndarray, planned_psi_rad: np.ndarray
    ) -> tuple[float, float]:
        """(l_h1's 95 % half-width, the shoulder's 95 % radius), mm, of the fit at `theta`
        (l_h1, l_h2, shoulder x, z) on the path so far and the planned grasp points (inf where
        that path cannot tell them: no arc yet)."""
        n = len(self._xz)
        xz = np.vstack([np.array(self._xz).reshape(-1, 2), np.asarray(planned_xz_mm, float).reshape(-1, 2)])
        psi = np.concatenate([np.array(self._psi), np.asarray(planned_psi_rad, float)])
        if xz.shape[0] < 8:
            return math.inf, math.inf
        normal = np.column_stack([np.cos(psi), np.sin(psi)])
        r = residuals(theta, xz, normal)
        r[n:] = 0.0  # the plan is the model's own path; the measured residuals give the spread
        jac = jacobian(theta, xz, normal)
        try:
            cov = slip_covariance(slip_shifts(theta, xz, normal, jac, r, 1.0, self.slip_mm))
            sigma2 = float(np.mean(r[:n] ** 2)) if n else 0.0
            cov = cov + sigma2 / DECIMATE * np.linalg.inv(jac.T @ jac) + np.diag(MODEL_FLOOR_MM[:4] ** 2)
        except np.linalg.LinAlgError:
            return math.inf, math.inf
        if not np.all(np.isfinite(cov)):
            return math.inf, math.inf
        return Z95 * math.sqrt(max(cov[0, 0], 0.0)), shoulder_radius_mm(cov[2:, 2:])

    def ratio(self, theta: np.ndarray, planned_xz_mm: np.ndarray, planned_psi_rad: np.ndarray) -> float:
        """The larger of the two foreseen widths over its target: at most 1 where the stop would be met."""
        l1, shoulder = self.widths(theta, planned_xz_mm, planned_psi_rad)
        return max(l1 / self.l1_target_mm, shoulder / self.shoulder_target_mm)
