"""Why the twin's LS row differs from the paper's: the path's shape and LS's chain, in numbers.

The paper's Figs. 4-6 are plots without printed numbers, so the path is compared through the
features that decide LS (eq. 28): where along the lift the elbow starts to rise, how far it rises,
how far the forearm angle psi turns while it does (the path's bend), and how strongly an error
in LS's own l_h2 moves the l_h1 it derives from the elbow path (d l_h1 / d l_h2). The paper's
Table 1 bounds that last one: its LS l_h2 was +16..+33 mm off and its l_h1 only -28..+9 mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dummyarm.arm.pose import elbow_from_grasp
from dummyarm.estimate.circle import ls_circle

LIFT_ONSET_DEG = 1.0  # the elbow "starts to lift" once q_h1 is this far above its start
SENSITIVITY_STEP_MM = 5.0


@dataclass(frozen=True)
class LsFeatures:
    lift_at_psi_deg: float  # the forearm's angle psi in S when the elbow starts to rise
    lift_span_deg: float  # the elbow's rise (q_h1's maximum minus its start)
    psi_turn_in_lift_deg: float  # how far psi turns while the elbow rises: the path's bend
    before_lift_share: float  # share of the samples before the elbow rises
    l1_lift_true_l2_mm: float  # LS l_h1 over the lift samples, elbow path from the true l_h2
    dl1_dl2: float  # d l_h1 / d l_h2 of that fit, around the true l_h2


def features(
    x_mm: np.ndarray, z_mm: np.ndarray, psi_rad: np.ndarray, q1_rad: np.ndarray, l2_mm: float
) -> LsFeatures:
    """The path features of one grasp path with its true shoulder flexion q1 and l_h2."""
    rise = np.rad2deg(q1_rad - q1_rad[0])
    lift = rise > LIFT_ONSET_DEG
    if lift.sum() < 3:
        nan = math.nan
        return LsFeatures(nan, float(rise.max()), nan, 1.0, nan, nan)
    i = int(np.argmax(lift))
    xz = np.column_stack([x_mm, z_mm])[lift]
    r = [
        ls_circle(elbow_from_grasp(xz, psi_rad[lift], l2_mm + d)).r_mm
        for d in (-SENSITIVITY_STEP_MM, 0.0, SENSITIVITY_STEP_MM)
    ]
    return LsFeatures(
        lift_at_psi_deg=float(np.rad2deg(psi_rad[i])),
        lift_span_deg=float(rise.max()),
        psi_turn_in_lift_deg=float(np.ptp(np.rad2deg(psi_rad[lift]))),
        before_lift_share=i / len(rise),
        l1_lift_true_l2_mm=float(r[1]),
        dl1_dl2=float((r[2] - r[0]) / (2 * SENSITIVITY_STEP_MM)),
    )


def markdown(
    paths: dict[int, dict[str, Any]], rows: list[dict[str, Any]], paper: list[dict[str, Any]]
) -> str:
    """One line per experiment: the path features and LS beside the paper's LS."""
    ls = {int(r["exp"]): r for r in rows if r["method"] == "LS"}
    theirs = {int(r["exp"]): r for r in paper if r["method"] == "LS"}
    out = [
        "| exp | l_h1 / l_h2 | elbow lifts at psi | lift span | psi turns in lift | samples before lift | "
        "LS l_h2 (paper) | LS l_h1 (paper) | LS l_h1 on the lift, true l_h2 | d l_h1 / d l_h2 |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for exp in sorted(paths):
        p, r, q = paths[exp], ls[exp], theirs[exp]
        f = features(
            np.asarray(p["x_mm"]),
            np.asarray(p["z_mm"]),
            np.asarray(p["psi_rad"]),
            np.asarray(p["truth_q1_rad"]),
            float(r["l_h2"]),
        )
        out.append(
            f"| {exp} | {r['l_h1']:g} / {r['l_h2']:g} | {f.lift_at_psi_deg:.0f}° | {f.lift_span_deg:.1f}° | "
            f"{f.psi_turn_in_lift_deg:.1f}° | {f.before_lift_share:.0%} | {_mm(r['l_h2_est'])} "
            f"({q['l_h2_est']:.1f}) | {_mm(r['l_h1_est'])} ({q['l_h1_est']:.1f}) | "
            f"{f.l1_lift_true_l2_mm:.1f} | {f.dl1_dl2:+.1f} |"
        )
    return "\n".join(out) + "\n"


def _mm(v: Any) -> str:
    return "n/d" if v is None or not math.isfinite(v) else f"{v:.1f}"
