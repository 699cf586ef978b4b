"""Table 1's metrics against the dummy's ground truth, and a row shaped like the paper's Table 1.

"Mean and std of the RMSE" (the paper is terse): for each sample k the error is the root of the
squared error of that sample, |q_est(k) - q_true(k)| for a joint, the Euclidean distance for the
elbow; mu and sigma are the mean and the standard deviation (ddof 0) of those per-sample errors
over the whole path. The shoulder is estimated once: its error is one distance, sigma 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dummyarm.arm.pose import wrap_rad
from dummyarm.arm.truth import Truth
from dummyarm.errors import DummyarmError
from dummyarm.estimate.result import EstimateResult

TABLE1_COLUMNS = (
    "exp", "l_h1", "l_h2", "method", "l_h1_est", "l_h2_est", "mu_q1", "sigma_q1", "mu_q2", "sigma_q2",
    "mu_elbow", "sigma_elbow", "mu_shoulder",
)  # fmt: skip


@dataclass(frozen=True)
class Table1Metrics:
    """Errors of one estimate: lengths (mm), joints (rad), elbow and shoulder positions (mm)."""

    l1_error_mm: float
    l2_error_mm: float
    mu_q1_rad: float
    sigma_q1_rad: float
    mu_q2_rad: float
    sigma_q2_rad: float
    mu_elbow_mm: float
    sigma_elbow_mm: float
    shoulder_error_mm: float


def table1_metrics(est: EstimateResult, truth: Truth) -> Table1Metrics:
    """The Table 1 metrics of `est` against `truth` (same samples, same time base)."""
    if truth.q1_rad.size != est.q1_rad.size:
        raise DummyarmError(
            f"truth has {truth.q1_rad.size} samples but the path has {est.q1_rad.size}: "
            "they must share the time base"
        )
    e1 = np.abs(wrap_rad(est.q1_rad - truth.q1_rad))
    e2 = np.abs(wrap_rad(est.q2_rad - truth.q2_rad))
    ee = np.linalg.norm(est.elbow_xz_mm - truth.elbow_xz_mm, axis=1)
    es = float(np.hypot(est.shoulder_x_mm - truth.shoulder_x_mm, est.shoulder_z_mm - truth.shoulder_z_mm))
    return Table1Metrics(
        float(est.l1_mm - truth.l1_mm),
        float(est.l2_mm - truth.l2_mm),
        float(np.mean(e1)),
        float(np.std(e1)),
        float(np.mean(e2)),
        float(np.std(e2)),
        float(np.mean(ee)),
        float(np.std(ee)),
        es,
    )


def table1_row(exp: int | str, est: EstimateResult, truth: Truth) -> dict[str, object]:
    """One row with the columns of the paper's Table 1 (for `dummyarm reproduce` and the bench)."""
    m = table1_metrics(est, truth)
    return {
        "exp": exp,
        "l_h1": truth.l1_mm,
        "l_h2": truth.l2_mm,
        "method": est.method.upper(),
        "l_h1_est": est.l1_mm,
        "l_h2_est": est.l2_mm,
        "mu_q1": m.mu_q1_rad,
        "sigma_q1": m.sigma_q1_rad,
        "mu_q2": m.mu_q2_rad,
        "sigma_q2": m.sigma_q2_rad,
        "mu_elbow": m.mu_elbow_mm,
        "sigma_elbow": m.sigma_elbow_mm,
        "mu_shoulder": m.shoulder_error_mm,
    }
