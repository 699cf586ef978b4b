"""Honest "determined" flags: a quantity is determined only when its error is, with high
confidence, within the tolerance (default 10 mm).

Every method states a 95 % half-width for l_h1, l_h2 and the shoulder (the shoulder's is the
radius of its 95 % region). The flag is true when margin x half-width <= tolerance and nothing
blocks it (too short an arc, a fit that hit a bound, units); the margin is MARGIN[method], or
MARGIN_FIT_WITH_FAULTS for the batch fit, whose intervals carry the grasp's faults. The margins
were calibrated on the twin's family of lifts (`tests/bench/estimate_trust.py` builds it from
the twin's paths, perturbed by `tests/support/perturb.py`: 5 humerus x 3 forearm lengths x 3
lifts, noise, outliers, gaps, slip, backlash, truncated lifts) so that at most 1 % of
"determined" values are off by more than the tolerance; the bench prints the rate measured per
method and the calibration for margins 1-3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dummyarm.estimate.numeric import eigvalsh
from dummyarm.estimate.quantiles import chi2_95

DEFAULT_TOLERANCE_MM = 10.0
CHI2_2D_95 = chi2_95(2)
# half-width multipliers per method, from the twin family (docs/method.md, "Honest flags")
MARGIN = {"ht": 1.5, "ls": 2.0, "fit": 2.0, "fit3d": 2.0}
# the batch fit's intervals carry the grasp's slip and play (faults.py), so on the twin family the
# interval itself is the bound; the online estimator's intervals carry the slip but not the play:
# MARGIN["fit"]
MARGIN_FIT_WITH_FAULTS = 1.0


@dataclass(frozen=True)
class Flag:
    determined: bool
    reason: str


def decide(
    method: str,
    name: str,
    halfwidth_mm: float,
    tolerance_mm: float,
    blockers: list[str] | None = None,
    margin: float | None = None,
) -> Flag:
    """The flag for one quantity from its 95 % half-width (mm) and any reason that blocks it."""
    margin = MARGIN[method] if margin is None else margin
    if blockers:
        return Flag(False, f"{name} not determined: " + "; ".join(blockers))
    if not np.isfinite(halfwidth_mm):
        return Flag(False, f"{name} not determined: no finite uncertainty (the path does not constrain it)")
    bound = margin * halfwidth_mm
    if bound <= tolerance_mm:
        return Flag(
            True,
            f"{name} determined: {margin:g} x 95 % half-width {halfwidth_mm:.1f} mm = {bound:.1f} "
            f"<= {tolerance_mm:g} mm",
        )
    return Flag(
        False,
        f"{name} not determined: {margin:g} x 95 % half-width {halfwidth_mm:.1f} mm = {bound:.1f} "
        f"> {tolerance_mm:g} mm",
    )


def shoulder_radius_mm(cov_xz: np.ndarray) -> float:
    """The radius (mm) of the shoulder's 95 % region: the worst direction of its 2x2 covariance."""
    c = np.asarray(cov_xz, dtype=float)
    if not np.isfinite(c).all():
        return float("inf")
    return float(np.sqrt(CHI2_2D_95 * max(float(eigvalsh(c)[-1]), 0.0)))
