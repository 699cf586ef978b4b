"""fit3d's choice between the arms that fit a 3D path: the motion's guarantee and a second minimum.

A sphere fit of a path off the plane can have more than one minimum: the issue's judge found
fit3d on a forearm 56-152 mm too short that fits the noisy path better than the truth, with a
tight interval. So fit3d solves from several starts: the joint fit's own, each local minimum of
a profile over l_h2 (the algebraic sphere through the elbow path each l_h2 implies, as joint.py's
start), and the l_h2 of the forearm's turn about the resting elbow (sphere_checks.py). Then:

- where the path starts with that turn, an arm whose elbow would move during it by more than a
  resting elbow gives (its l_h2 far from the turn's) is ruled out: the motion holds it still;
- if no arm is left, nothing is determined; if another arm, more than half the tolerance away,
  costs within noise of the best (chi^2, 5 dof, at 95 %), l_h1 and the shoulder (and l_h2 if the
  two differ in it) are not determined: the path does not tell the two apart.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dummyarm.errors import DummyarmError
from dummyarm.estimate.joint import L2_GRID_MM, JointModel, algebraic_sphere, fit_joint_model
from dummyarm.estimate.model import residuals
from dummyarm.estimate.sphere_checks import SECOND_MIN_CHI2, resting_turn

# what a degenerate sphere or a start that finds no arm raises (scipy's bounds and solver: ValueError)
NO_ARM = (DummyarmError, np.linalg.LinAlgError, ValueError)

PROFILE_SAMPLES = 600
CHOICE_SAMPLES = 2000  # the l_h2 profile runs on this many evenly spaced samples
MAX_PROFILE_MINIMA = 3
OUTLIER_SIGMAS = 5.0


@dataclass
class ArmChoice:
    model: JointModel
    blockers: list[str] = field(default_factory=list)  # for l_h1 and the shoulder
    l2_blockers: list[str] = field(default_factory=list)
    turn_l2_mm: float = float("nan")
    turn_sweep_mm: float = float("nan")  # the chosen arm's elbow's motion during the turn
    rival_l2_mm: float = float("nan")  # a second arm within noise, if any


def _profile_starts(xyz: np.ndarray, axis: np.ndarray) -> list[np.ndarray]:
    """(l1, l2, S) at the local minima of the algebraic sphere's rms misfit over l_h2."""
    step = -(-xyz.shape[0] // PROFILE_SAMPLES)
    x, u = xyz[::step], axis[::step]
    cost = np.empty(L2_GRID_MM.size)
    fits = []
    for k, l2 in enumerate(L2_GRID_MM):
        pts = x - l2 * u
        try:
            c, r = algebraic_sphere(pts)
        except NO_ARM:  # degenerate elbow samples for this l2: not a minimum
            cost[k] = np.inf
            fits.append((np.zeros(3), 1.0))
            continue
        cost[k] = float(np.sqrt(np.mean((np.linalg.norm(pts - c, axis=1) - r) ** 2)))
        fits.append((c, r))
    minima = [
        k for k in range(cost.size) if np.isfinite(cost[k]) and cost[k] <= cost[max(k - 3, 0) : k + 4].min()
    ]
    minima = sorted(minima, key=lambda k: cost[k])[:MAX_PROFILE_MINIMA]
    return [np.concatenate(([fits[k][1], L2_GRID_MM[k]], fits[k][0])) for k in minima]


def _cost(model: JointModel, xyz: np.ndarray, axis: np.ndarray, scale_mm: float) -> float:
    """Sum of squared residuals over every sample, each capped at OUTLIER_SIGMAS x scale."""
    r = residuals(model.theta, xyz, axis)
    return float(np.sum(np.minimum(r**2, (OUTLIER_SIGMAS * scale_mm) ** 2)))


def _distinct(a: np.ndarray, b: np.ndarray, tolerance_mm: float) -> bool:
    return bool(abs(a[0] - b[0]) > tolerance_mm / 2 or abs(a[1] - b[1]) > tolerance_mm / 2) or bool(
        np.linalg.norm(a[2:] - b[2:]) > tolerance_mm / 2
    )


def choose_arm(
    xyz: np.ndarray,
    axis: np.ndarray,
    model: JointModel,
    noise_mm: float,
    tolerance_mm: float,
    grasp_slip_mm: float,
    turn_xyz: np.ndarray | None = None,
) -> ArmChoice:
    """The arm fit3d reports, among `model` (the joint fit's) and the fits from the other starts.

    The candidates are solved and compared on at most CHOICE_SAMPLES evenly spaced samples (a slow
    lift has ten thousand); the one chosen is solved again on every sample. `turn_xyz` are the
    grasp points the resting turn is found in (default `xyz`; the measured ones where `xyz` has the
    dummy's shoulder motion taken out, dummy_chain.py).
    """
    turn = resting_turn(xyz if turn_xyz is None else turn_xyz, axis, noise_mm)
    full = (xyz, axis)
    step = -(-xyz.shape[0] // CHOICE_SAMPLES)
    xyz, axis = xyz[::step], axis[::step]

    def on_every_sample(m: JointModel) -> JointModel:
        if m is model:
            return m
        return fit_joint_model(*full, x0=m.theta, warm_only=True, grasp_slip_mm=grasp_slip_mm)

    starts = _profile_starts(xyz, axis)
    if turn is not None:
        try:
            c, r = algebraic_sphere(xyz - turn.l2_mm * axis)
            starts.append(np.concatenate(([r, turn.l2_mm], c)))
        except NO_ARM:  # a degenerate elbow path for the turn's l2: no start from it
            pass
    models = [model]
    for x0 in starts:
        try:
            m = fit_joint_model(xyz, axis, x0=x0, warm_only=True, grasp_slip_mm=grasp_slip_mm)
        except NO_ARM:  # a start that finds no arm is no candidate
            continue
        if all(_distinct(m.theta, o.theta, 1.0) for o in models):
            models.append(m)
    scale = max(min(m.sigma_mm for m in models), noise_mm, 1e-3)
    costs = {id(m): _cost(m, xyz, axis, scale) for m in models}
    choice = ArmChoice(model)
    pool = models
    if turn is not None:
        choice.turn_l2_mm = turn.l2_mm
        pool = [m for m in models if turn.sweep_mm(m.theta[1]) <= turn.allowed_sweep_mm]
        if not pool:
            best = min(models, key=lambda m: costs[id(m)])
            choice.model = on_every_sample(best)
            choice.turn_sweep_mm = turn.sweep_mm(best.theta[1])
            reason = (
                f"every arm that fits has its elbow move {choice.turn_sweep_mm:.1f} mm or more while the "
                f"forearm turns about the resting elbow (which gives {turn.allowed_sweep_mm:.1f} mm)"
            )
            choice.blockers.append(reason)
            choice.l2_blockers.append(reason)
            return choice
    # an arm on a bound of the search is no arm the path shows: the others first
    free = [m for m in pool if not m.at_bound] or pool
    best = min(free, key=lambda m: costs[id(m)])
    choice.model = on_every_sample(best)
    if turn is not None:
        choice.turn_sweep_mm = turn.sweep_mm(best.theta[1])
    # the cost scale: the best arm's residual variance, widened by its residuals' correlation time
    var = max(best.sigma_mm, noise_mm, 1e-3) ** 2 * max(best.correlation_time, 1.0)
    for m in pool:
        if m is best or not _distinct(m.theta, best.theta, tolerance_mm):
            continue
        if (costs[id(m)] - costs[id(best)]) / var <= SECOND_MIN_CHI2:
            choice.rival_l2_mm = float(m.theta[1])
            reason = (
                f"a second arm fits within noise (l_h1 {m.theta[0]:.0f}, l_h2 {m.theta[1]:.0f} mm against "
                f"{best.theta[0]:.0f}, {best.theta[1]:.0f}): the path does not tell them apart"
            )
            choice.blockers.append(reason)
            if abs(m.theta[1] - best.theta[1]) > tolerance_mm / 2:
                choice.l2_blockers.append(reason)
            break
    return choice
