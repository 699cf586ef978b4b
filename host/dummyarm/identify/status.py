"""How identify shows a length while it runs (the status line and the live view): a number only
when it is one.

The online estimate's 95 % half-width is a linearisation: before the elbow lifts, the humerus is
unobserved and the half-width can be 1e15 mm, and l_h2's value jumps by hundreds of millimetres
between re-solves. Such a length is shown as undetermined, not as a number. A half-width within
INFORMATIVE_HALFWIDTH_MM is shown as its interval; the estimator's own flag says when it is
determined (`estimate.flags`: 2 x half-width <= 10 mm).
"""

from __future__ import annotations

import math

# The online estimator's own threshold for a solve worth keeping (every parameter to +-50 mm,
# `estimate.online`), and a seventh of a human humerus's 150-500 mm: a wider interval says
# nothing about the arm.
INFORMATIVE_HALFWIDTH_MM = 50.0


def interval_mm(value_mm: float | None, halfwidth_mm: float | None) -> tuple[float, float] | None:
    """The 95 % interval (low, high) when it is informative, else None (undetermined)."""
    if value_mm is None or halfwidth_mm is None:
        return None
    if not (math.isfinite(value_mm) and math.isfinite(halfwidth_mm)):
        return None
    if not 0.0 <= halfwidth_mm <= INFORMATIVE_HALFWIDTH_MM:
        return None
    return value_mm - halfwidth_mm, value_mm + halfwidth_mm


def length_text(name: str, value_mm: float | None, halfwidth_mm: float | None, determined: bool) -> str:
    """e.g. "l_h1 undetermined", "l_h1 312.4 [270.1, 354.7] mm", "l_h1 299.0 [294.2, 303.8] mm determined"."""
    interval = interval_mm(value_mm, halfwidth_mm)
    if interval is None:
        return f"{name} undetermined"
    text = f"{name} {value_mm:.1f} [{interval[0]:.1f}, {interval[1]:.1f}] mm"
    return f"{text} determined" if determined else text
