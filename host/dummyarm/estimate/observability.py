"""Observability of l_h1: how wide its interval is for a given lift, and how much more lift it needs.

The joint fit's covariance is sigma^2 (J^T J)^-1 (joint.py), and J depends only on where the
samples are on the arm (q_h1, q_h2) and on the model, not on the measured noise; so the interval
a longer lift would give can be predicted before the robot moves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dummyarm.arm.path import GraspPath
from dummyarm.arm.pose import forward
from dummyarm.errors import DummyarmError
from dummyarm.estimate.joint import MAX_L1_HALFWIDTH_MM
from dummyarm.estimate.model import jacobian
from dummyarm.estimate.result import EstimateResult

Z95 = 1.959964
NOMINAL_LIFT_RATE_RAD_S = np.deg2rad(5.0)  # assumed when the elbow has not started to lift yet


def predicted_l1_halfwidth_mm(
    l1_mm: float, l2_mm: float, q1_rad: np.ndarray, q2_rad: np.ndarray, sigma_mm: float
) -> float:
    """The 95 % half-width of l_h1 a joint fit would have on samples at (q_h1, q_h2) with noise sigma.

    sigma is the rms of the fit's residuals (the radial scatter of the elbow, mm).
    """
    shoulder = np.zeros(2)
    _, grasp, psi = forward(l1_mm, l2_mm, shoulder, q1_rad, q2_rad)
    normal = np.column_stack((np.cos(psi), np.sin(psi)))
    jac = jacobian(np.array([l1_mm, l2_mm, 0.0, 0.0]), grasp, normal)
    jtj = jac.T @ jac
    if np.linalg.cond(jtj) > 1e14:
        return float("inf")
    return float(Z95 * sigma_mm * np.sqrt(np.linalg.inv(jtj)[0, 0]))


@dataclass(frozen=True)
class LiftAdvice:
    """How far the current path determines l_h1 and what more lift would reach the target."""

    halfwidth_mm: float  # predicted 95 % half-width of l_h1 with the samples so far
    target_halfwidth_mm: float
    extra_lift_deg: float  # more elbow lift needed (0 when already there; nan when unreachable)
    extra_time_s: float  # at the lift rate seen so far
    reachable: bool  # False when even a lift to `max_q1_deg` would not get there


def lift_needed(
    path: GraspPath,
    fit: EstimateResult,
    target_halfwidth_mm: float = MAX_L1_HALFWIDTH_MM,
    max_q1_deg: float = 90.0,
) -> LiftAdvice:
    """Predict how much longer the lift must go on for l_h1's interval to reach +-target.

    The lift is extended at its current rate (the last 0.5 s of q_h1, or 5 deg/s if the elbow
    is still on the table) with the forearm's angle to the humerus held, at the path's sample
    interval, and the interval is predicted from the fit's own residual scatter.
    """
    if fit.method != "fit":
        raise DummyarmError("lift_needed: needs the result of the joint fit (method 'fit')")
    q1 = np.unwrap(fit.q1_rad)
    q2 = fit.q2_rad
    sigma = fit.diagnostics.get("residual_rms_mm", float("nan"))
    dt = float(np.median(np.diff(path.t_s))) if len(path) > 1 else 0.01
    tail = path.t_s >= path.t_s[-1] - 0.5
    rate = float(np.polyfit(path.t_s[tail], q1[tail], 1)[0]) if tail.sum() > 2 else 0.0
    if rate < np.deg2rad(1.0):
        rate = NOMINAL_LIFT_RATE_RAD_S
    now = predicted_l1_halfwidth_mm(fit.l1_mm, fit.l2_mm, q1, q2, sigma)
    if now <= target_halfwidth_mm:
        return LiftAdvice(now, target_halfwidth_mm, 0.0, 0.0, True)
    n_max = int(np.ceil((np.deg2rad(max_q1_deg) - q1[-1]) / (rate * dt)))
    for k in range(5, max(n_max, 0) + 1, 5):
        extra_q1 = q1[-1] + rate * dt * np.arange(1, k + 1)
        hw = predicted_l1_halfwidth_mm(
            fit.l1_mm,
            fit.l2_mm,
            np.concatenate((q1, extra_q1)),
            np.concatenate((q2, np.full(k, q2[-1]))),
            sigma,
        )
        if hw <= target_halfwidth_mm:
            return LiftAdvice(now, target_halfwidth_mm, float(np.rad2deg(rate * dt * k)), k * dt, True)
    return LiftAdvice(now, target_halfwidth_mm, float("nan"), float("nan"), False)
