"""A shoulder that moves during the lift: the budget every method's intervals allow for.

Every method assumes a fixed shoulder (the paper's, Sec. II-A), which the dummy's is in S. A
person's is not: the scapula carries the glenohumeral centre upward as the humerus elevates (the
scapulohumeral rhythm, docs/sources.md), and off the plane the dummy's own shoulder is three
hinges on offset axes, not a ball (its abduction axis 36 mm behind the flexion axis, its rotation
axis 32 mm below it: hardware/layout.py). A shoulder moving by c mm in a direction e, in
proportion to the humerus's rise over the lift (0 at rest, 1 at the top), bends the elbow's path
off the circle (sphere) the methods fit; the path cannot tell that from a longer humerus, so, as
for the grasp's slip (faults.py), c gets a stated budget: the consider covariance (Schmidt 1966;
Tapley, Schutz & Born 2004, ch. 6) of a zero-mean prior of sigma = budget / 1.96 on each axis,
A s^2 A^T with A = (J^T J)^-1 J^T dr/dc, added to l_h1's and the shoulder's covariance.

The methods weight the elbow path differently (the fit every sample, so the resting elbow weighs
its dwell; HT and LS the elbow arc by its length), so A is computed both ways and the wider
taken: the budget widens, never narrows. The estimates themselves never change.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from dummyarm.estimate.faults import Z95, check_budget_mm
from dummyarm.estimate.flags import MARGIN, MARGIN_FIT_WITH_FAULTS, decide
from dummyarm.estimate.quantiles import chi2_95, t975
from dummyarm.estimate.result import EstimateResult

MAX_SHOULDER_MOTION_MM = 100.0
# `--subject person`: a person's shoulder centre rises with elevation; 30 mm is the largest
# rise and about what a 2:1 rhythm gives over a 45 deg lift (docs/method.md, "A moving shoulder")
PERSON_SHOULDER_MOTION_MM = 30.0
SUBJECTS = {"dummy": 0.0, "person": PERSON_SHOULDER_MOTION_MM}
# the dummy's shoulder off the plane (hardware/layout.py's CAD): the flexion axis's point moves
# by these lever arms times the abduction's and the rotation's turn
DUMMY_ABDUCTION_LEVER_MM = 35.9
DUMMY_ROTATION_LEVER_MM = 32.2
HALFWIDTH_REASON = " x 95 % half-width "  # a flag decided on its interval alone (flags.decide)
ARC_STEP_MM = 2.0  # HT's and LS's weighting: one elbow point per 2 mm of its path


def check_shoulder_motion(budget_mm: float) -> float:
    """The shoulder-motion budget (mm) if it is one, else a one-line DummyarmError."""
    return check_budget_mm(budget_mm, "--shoulder-motion-mm", MAX_SHOULDER_MOTION_MM)


def _by_arc_length(elbow: np.ndarray) -> np.ndarray:
    """Indices of one elbow point per ARC_STEP_MM of its path (HT's and LS's weighting)."""
    s = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(elbow, axis=0), axis=1))))
    _, first = np.unique(np.floor(s / ARC_STEP_MM), return_index=True)
    return first


def _consider(elbow: np.ndarray, shoulder: np.ndarray, sigma_mm: float) -> np.ndarray:
    """(1 + D)^2 consider covariance of (l_h1, shoulder) for a shoulder moving along the rise."""
    h = elbow - shoulder
    dist = np.linalg.norm(h, axis=1)
    u = h / np.maximum(dist, 1e-9)[:, None]
    rest = np.median(u[: max(5, u.shape[0] // 20)], axis=0)
    rise = np.arccos(np.clip(u @ (rest / np.linalg.norm(rest)), -1.0, 1.0))
    progress = np.clip(rise / max(float(rise.max()), 1e-9), 0.0, 1.0)
    jac = np.column_stack((-np.ones(u.shape[0]), -u))  # r_i = |E_i - S| - l_h1
    g = -u * progress[:, None]  # d r_i / d c along each axis
    jtj = jac.T @ jac
    if np.linalg.cond(jtj) > 1e12:
        return np.full((jac.shape[1],) * 2, np.inf)
    a = np.linalg.solve(jtj, jac.T @ g)
    return a @ a.T * sigma_mm**2


def motion_covariance(elbow: np.ndarray, shoulder: np.ndarray, budget_mm: float) -> np.ndarray:
    """The wider of the fit's and the arc-length weighting's consider covariance of (l_h1, S)."""
    sigma = budget_mm / Z95
    dense = _consider(elbow, shoulder, sigma)
    sparse = _consider(elbow[_by_arc_length(elbow)], shoulder, sigma)
    return dense if np.trace(dense) >= np.trace(sparse) else sparse


def dummy_axes_motion_mm(elbow: np.ndarray, shoulder: np.ndarray) -> float:
    """How far the dummy's flexion-axis point can move off the plane (mm): its levers times the
    elbow's turn about the vertical through the shoulder (abduction; rotation bounded by the same)."""
    h = elbow - shoulder
    azimuth = np.unwrap(np.arctan2(h[:, 1], h[:, 0]))
    turn = float(np.ptp(azimuth))
    return (DUMMY_ABDUCTION_LEVER_MM + DUMMY_ROTATION_LEVER_MM) * turn


def widen(
    result: EstimateResult, elbow: np.ndarray, budget_mm: float, what: str = "the stated shoulder motion"
) -> EstimateResult:
    """`result` with l_h1's and the shoulder's intervals widened for a shoulder moving budget_mm.

    `elbow` (N, 2) in S or (N, 3) is the elbow path the result implies. A flag that was not
    determined stays so; one that was is decided again on the wider interval.
    """
    params = np.asarray(result.model.params, float)
    dim = elbow.shape[1]
    if budget_mm <= 0.0 or not np.isfinite(params).all() or not np.isfinite(elbow).all():
        return result
    shoulder = params[2 : 2 + dim]
    cov = motion_covariance(elbow, shoulder, budget_mm)
    tq = t975(max(elbow.shape[0] - 2 - dim, 1))
    names = ["shoulder_x", "shoulder_z"] if dim == 2 else ["shoulder_x", "shoulder_y", "shoulder_z"]
    ci = dict(result.ci95_mm)
    for k, name in enumerate(["l1", *names]):
        if name in ci and ci[name] is not None and np.isfinite(ci[name]).all():
            lo, hi = ci[name]
            mid, half = (lo + hi) / 2.0, (hi - lo) / 2.0
            add = tq * np.sqrt(max(float(cov[k, k]), 0.0))
            half = float(np.hypot(half, add)) if np.isfinite(add) else np.inf
            ci[name] = (mid - half, mid + half)
    l1_half = (ci["l1"][1] - ci["l1"][0]) / 2.0 if "l1" in ci else np.inf  # inf: unbounded
    old_sh = float(result.diagnostics.get("shoulder_radius_mm", 0.0) or 0.0)
    chi = float(np.sqrt(chi2_95(dim)))
    ev = np.linalg.eigvalsh(cov[1:, 1:]) if np.isfinite(cov).all() else np.array([np.inf])
    sh_radius = float(np.hypot(old_sh, chi * np.sqrt(max(float(ev.max()), 0.0))))
    margin = MARGIN_FIT_WITH_FAULTS if result.method == "fit" else MARGIN[result.method]
    flags = dict(result.flags)
    warnings = list(result.warnings)
    note = f" (allowing for {what}: {budget_mm:.3g} mm)"
    for q, name, half in (("l1", "l_h1", l1_half), ("shoulder", "shoulder", sh_radius)):
        _decide_again(result, flags, warnings, q, name, half, margin, note)
    diagnostics = {
        **result.diagnostics,
        "shoulder_motion_mm": budget_mm,
        "l1_halfwidth_mm": l1_half,
        "shoulder_radius_mm": sh_radius,
    }
    return dataclasses.replace(
        result, ci95_mm=ci, flags=flags, warnings=tuple(warnings), diagnostics=diagnostics
    )


def widen_shoulder(result: EstimateResult, allowance_mm: float, why: str | None) -> EstimateResult:
    """`result` with the shoulder's intervals and radius widened by `allowance_mm` (a bound on a
    shift of the whole path's shoulder, which leaves l_h1 as it is: fit3d's chain anchor), its flag
    decided again; `why` (if given) is said where the flag falls."""
    if allowance_mm <= 0.0:
        return result
    ci = dict(result.ci95_mm)
    for name in ("shoulder_x", "shoulder_y", "shoulder_z"):
        if ci.get(name) is not None and np.isfinite(ci[name]).all():
            ci[name] = (ci[name][0] - allowance_mm, ci[name][1] + allowance_mm)
    sh_radius = float(result.diagnostics.get("shoulder_radius_mm", 0.0) or 0.0) + allowance_mm
    flags, warnings = dict(result.flags), list(result.warnings)
    because = f": {why}" if why else ""
    note = f" (allowing {allowance_mm:.1f} mm for the shoulder joints at the start{because})"
    _decide_again(result, flags, warnings, "shoulder", "shoulder", sh_radius, MARGIN[result.method], note)
    diagnostics = {**result.diagnostics, "shoulder_radius_mm": sh_radius, "anchor_allowance_mm": allowance_mm}
    return dataclasses.replace(
        result, ci95_mm=ci, flags=flags, warnings=tuple(warnings), diagnostics=diagnostics
    )


def _decide_again(
    result: EstimateResult,
    flags: dict,
    warnings: list[str],
    q: str,
    name: str,
    half_mm: float,
    margin: float,
    note: str,
) -> None:
    """Flag `q` decided again on a widened half-width, in `flags` and `warnings`: one blocked for
    another reason stays so, with that reason; one that falls says why, `note` appended."""
    old = flags[q]
    if not old.determined and HALFWIDTH_REASON not in old.reason:
        return
    flags[q] = decide(result.method, name, half_mm, result.tolerance_mm, None, margin)
    if not flags[q].determined:
        flags[q] = dataclasses.replace(flags[q], reason=flags[q].reason + note)
        warnings[:] = [w for w in warnings if not w.startswith(old.reason)]
        warnings.insert(0, flags[q].reason)
