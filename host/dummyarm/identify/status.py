"""How identify shows a length while it runs (the status line and the live view): a number only
when it is one.

The online estimate's 95 % half-width is a linearisation: before the elbow lifts, the humerus is
unobserved and the half-width can be 1e15 mm, or a tight interval sits about l_h1 = 1 mm; l_h2's
value jumps by hundreds of millimetres between re-solves. Such a length is shown as undetermined,
not as a number. A length a human arm can have (`identify.limits`' plausible ranges, those of the
stop rule) with a half-width within INFORMATIVE_HALFWIDTH_MM is shown with its interval; the
estimator's own flag says when it is determined (`estimate.flags`: 2 x half-width <= 10 mm).
"""

from __future__ import annotations

import math

from dummyarm.identify.limits import L1_PLAUSIBLE_MM, L2_PLAUSIBLE_MM

PLAUSIBLE_MM = {"l_h1": L1_PLAUSIBLE_MM, "l_h2": L2_PLAUSIBLE_MM}
# The online estimator's own threshold for a solve worth keeping (every parameter to +-50 mm,
# `estimate.online`), and a seventh of a human humerus's 150-500 mm: a wider interval says
# nothing about the arm.
INFORMATIVE_HALFWIDTH_MM = 50.0


def interval_mm(name: str, value_mm: float | None, halfwidth_mm: float | None) -> tuple[float, float] | None:
    """The 95 % interval (low, high) of length `name` ("l_h1", "l_h2") when it is informative,
    else None (undetermined)."""
    if value_mm is None or halfwidth_mm is None:
        return None
    if not (math.isfinite(value_mm) and math.isfinite(halfwidth_mm)):
        return None
    low, high = PLAUSIBLE_MM[name]
    if not (0.0 <= halfwidth_mm <= INFORMATIVE_HALFWIDTH_MM and low <= value_mm <= high):
        return None
    return value_mm - halfwidth_mm, value_mm + halfwidth_mm


def length_text(name: str, value_mm: float | None, halfwidth_mm: float | None, determined: bool) -> str:
    """e.g. "l_h1 undetermined", "l_h1 312.4 [270.1, 354.7] mm", "l_h1 299.0 [294.2, 303.8] mm determined"."""
    interval = interval_mm(name, value_mm, halfwidth_mm)
    if interval is None:
        return f"{name} undetermined"
    text = f"{name} {value_mm:.1f} [{interval[0]:.1f}, {interval[1]:.1f}] mm"
    return f"{text} determined" if determined else text
