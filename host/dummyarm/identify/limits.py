"""The stop rules of `dummyarm identify`: determined, or any safety limit reached.

Every robot sample is checked, in this order (the first that holds names the stop):

- force: FRI's measured external joint torques mapped to a wrench at the grasp,
  f = (J^T)^+ tau_ext at the measured joints; the force's magnitude against `max_force_n`;
- joint_range: the arm's shoulder and elbow flexion, from the online estimate (eq. 29), within
  `joint_margin_deg` of the safe range in params.toml (only once the estimate knows the shoulder,
  l_h1 within +-20 mm and the elbow moved: before that q_h1 cannot be told from the path);
- workspace: the measured grasp in S outside the box spanned by eq. 3's line plus a margin, or
  further than `plane_margin_mm` out of S;
- speed: a measured joint faster than `speed_factor` times its 2.5 % limit (averaged over 0.1 s),
  unless the grasp is closing on the commanded pose (the impedance's catch-up, `SpeedWatch`);
- session: FRI leaving COMMANDING_ACTIVE, or its quality below GOOD;
- determined: l_h1's 95 % half-width <= `target_mm`, the shoulder's 95 % radius <=
  `shoulder_target_mm` and both lengths determined.

The force limit holds after a stop too: `ForceWatch` follows it in every phase, and while it is
exceeded the loop holds the lowering (`Commander.held`); every excursion is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from dummyarm.identify.online import Snapshot
from dummyarm.params import HardwareParams
from dummyarm.robot import kinematics, lbr_application
from dummyarm.robot.kinematics import TcpTransform

SPEED_WINDOW_S = 0.1
# The lead must have fallen by CATCH_UP_MIN_M within CATCH_UP_WINDOW_S for the robot to count as
# closing it: the joints swing on in the null space (10 Nm/rad) for a few tenths of a second after
# the grasp has caught up (docs/identify.md, "Speed").
CATCH_UP_MIN_M = 0.001
CATCH_UP_WINDOW_S = 0.5
# Before the elbow has left its rest the path cannot tell l_h1 (the fit may still report a tight
# interval about a nonsense length), so "determined" also asks for elbow travel and lengths a
# human arm can have.
MIN_ELBOW_TRAVEL_MM = 20.0
L1_PLAUSIBLE_MM = (150.0, 500.0)
L2_PLAUSIBLE_MM = (100.0, 400.0)


@dataclass(frozen=True)
class StopRules:
    target_mm: float = 5.0  # l_h1's 95 % half-width that ends the lift
    l2_target_mm: float = 5.0  # l_h2 counts as determined within this half-width
    shoulder_target_mm: float = 5.0  # the shoulder's 95 % radius that ends the lift, with l_h1's
    max_force_n: float = lbr_application.GRASP_FORCE_LIMIT_N
    joint_margin_deg: float = 5.0
    workspace_margin_mm: float = 50.0
    plane_margin_mm: float = 30.0
    speed_factor: float = 1.5
    q1_range_deg: tuple[float, float] = (-10.0, 180.0)
    q2_range_deg: tuple[float, float] = (0.0, 145.0)

    @classmethod
    def for_arm(cls, params: HardwareParams, **overrides: float) -> StopRules:
        """The rules with the shoulder and elbow flexion ranges of params.toml."""
        ranges = {j.name: tuple(j.range_deg) for j in params.joints}
        return cls(q1_range_deg=ranges["shoulder_flexion"], q2_range_deg=ranges["elbow_flexion"], **overrides)


def grasp_force_n(joints_rad: np.ndarray, external_torque_nm: np.ndarray, tcp: TcpTransform) -> np.ndarray:
    """The force (3,) at the grasp that the measured external joint torques correspond to (N, base frame)."""
    jac = kinematics.jacobian(joints_rad, tcp)
    wrench = np.linalg.lstsq(jac.T, np.asarray(external_torque_nm, float), rcond=None)[0]
    return wrench[:3]


def determined(snap: Snapshot | None, rules: StopRules) -> bool:
    """l_h1 within +-target_mm and l_h2 within +-l2_target_mm (95 %), the estimator's own flag, and
    an elbow that has moved and lengths a human arm can have."""
    if snap is None or not snap.flagged_determined:
        return False
    return (
        snap.l1_halfwidth_mm <= rules.target_mm
        and snap.shoulder_halfwidth_mm <= rules.shoulder_target_mm
        and snap.l2_halfwidth_mm <= rules.l2_target_mm
        and L1_PLAUSIBLE_MM[0] <= snap.l1_mm <= L1_PLAUSIBLE_MM[1]
        and L2_PLAUSIBLE_MM[0] <= snap.l2_mm <= L2_PLAUSIBLE_MM[1]
        and snap.elbow_travel_mm >= MIN_ELBOW_TRAVEL_MM
    )


def joint_range_violation(snap: Snapshot | None, rules: StopRules) -> str | None:
    """What leaves the safe range at the snapshot's sample, or None (also while no shoulder is known)."""
    if snap is None or not snap.flagged_determined or snap.l1_halfwidth_mm > 20.0:
        return None
    if snap.elbow_travel_mm < MIN_ELBOW_TRAVEL_MM:
        return None  # the elbow has not moved: the shoulder, and so q_h1, is not known yet
    if not L1_PLAUSIBLE_MM[0] <= snap.l1_mm <= L1_PLAUSIBLE_MM[1]:
        return None  # no shoulder known yet: q_h1 cannot be told
    m = rules.joint_margin_deg
    q1, q2 = snap.q1_deg, snap.q2_deg
    lo1, hi1 = rules.q1_range_deg
    lo2, hi2 = rules.q2_range_deg
    # The arm rests on its extension stop, so the low ends are limits only when passed.
    if q1 > hi1 - m or q1 < lo1 - m:
        return f"shoulder flexion {q1:.1f} deg (safe range {lo1:g}..{hi1:g} deg, margin {m:g})"
    if q2 > hi2 - m or q2 < lo2 - m:
        return f"elbow flexion {q2:.1f} deg (safe range {lo2:g}..{hi2:g} deg, margin {m:g})"
    return None


def workspace_violation(
    xyz_s_mm: np.ndarray, offset_s_mm: tuple[float, float], rules: StopRules
) -> str | None:
    """The grasp (x, y, z in S, mm) outside the line's box plus margins, or None."""
    x, y, z = xyz_s_mm
    m = rules.workspace_margin_mm
    x_lo, x_hi = sorted((0.0, offset_s_mm[0]))
    z_lo, z_hi = sorted((0.0, offset_s_mm[1]))
    if abs(y) > rules.plane_margin_mm:
        return f"grasp {y:.0f} mm out of the sagittal plane (limit {rules.plane_margin_mm:g})"
    if not (x_lo - m <= x <= x_hi + m and z_lo - m <= z <= z_hi + m):
        return f"grasp at x {x:.0f}, z {z:.0f} mm in S, outside the line's box by more than {m:g} mm"
    return None


@dataclass
class ForceExcursion:
    """One stretch of samples with the grasp force over the limit."""

    phase: str  # the commander's phase when it began
    t_start_s: float
    t_end_s: float
    peak_n: float
    samples: int = 1
    held: bool = False  # the lowering was held for it (it would have pressed into the force)


def pushes_into(force_n: np.ndarray, motion: np.ndarray) -> bool:
    """Whether moving the grasp along `motion` goes against `force_n`, the force the arm exerts on it."""
    return float(np.dot(force_n, motion)) < 0.0


class ForceWatch:
    """The grasp force against its limit in every phase; `over` while it is exceeded."""

    def __init__(self, limit_n: float) -> None:
        self.limit_n = limit_n
        self.excursions: list[ForceExcursion] = []
        self.over = False

    def update(self, t_s: float, phase: str, force_n: float) -> None:
        was, self.over = self.over, force_n > self.limit_n
        if self.over and not was:
            self.excursions.append(ForceExcursion(phase, t_s, t_s, force_n))
        elif self.over:
            last = self.excursions[-1]
            last.t_end_s, last.peak_n = t_s, max(last.peak_n, force_n)
            last.samples += 1


class SpeedWatch:
    """Joint speeds over the last SPEED_WINDOW_S of measured joints, against the limit.

    Under Cartesian impedance the measured joints are not what the host commands: the command
    (bounded by `identify.safety.SpeedBound` and the reply process, never over the limit) moves
    the spring's set point, and the grasp follows as the arm lets it. On eq. 3's line the set
    point runs 170-240 mm ahead of the grasp (the 17-24 N pull that lifts the arm); when the arm
    gives way (the elbow rising, the forearm passing vertical) the robot closes that lead at up to
    1.5x its joint limit (A2 3.7 deg/s, the grasp at 29 mm/s beside the set point's 6.7 mm/s,
    docs/identify.md), and the joints swing on in the null space for a few tenths of a second. A
    joint over `factor` x its limit while the grasp closes on the commanded pose (`lead_m` fallen
    within CATCH_UP_WINDOW_S) is that catch-up, bounded by the force the lead stores (the force
    rule); it is counted (`catch_up_share`), not a stop. Over the limit with the lead steady or
    growing, the robot moves on its own: a stop.
    """

    def __init__(self, limit_rad_s: np.ndarray, factor: float) -> None:
        self.base = np.asarray(limit_rad_s, float)
        self.limit = self.base * factor
        self._history: list[tuple[float, np.ndarray]] = []
        self._leads: list[tuple[float, float]] = []
        self.peak_share = 0.0  # the fastest joint seen, as a share of its 2.5 % limit
        self.catch_up_share = 0.0  # the fastest seen while closing the spring's lead
        self.catch_ups = 0  # samples over the limit while closing it

    def check(self, t_s: float, joints_rad: np.ndarray, lead_m: float | None = None) -> str | None:
        """None, or why the measured joints are too fast; `lead_m`: grasp to commanded pose (m)."""
        if lead_m is not None and math.isfinite(lead_m):
            self._leads.append((t_s, float(lead_m)))
        while self._leads and t_s - self._leads[0][0] > CATCH_UP_WINDOW_S:
            self._leads.pop(0)
        self._history.append((t_s, np.asarray(joints_rad, float)))
        while len(self._history) > 2 and t_s - self._history[1][0] >= SPEED_WINDOW_S:
            self._history.pop(0)
        t0, q0 = self._history[0]
        if t_s - t0 < SPEED_WINDOW_S * 0.9:
            return None
        speed = np.abs(joints_rad - q0) / (t_s - t0)
        ratio = speed / self.limit
        share = float(np.max(speed / self.base))
        self.peak_share = max(self.peak_share, share)
        if np.max(ratio) <= 1.0:
            return None
        if self._leads and self._leads[-1][1] < max(v for _, v in self._leads) - CATCH_UP_MIN_M:
            self.catch_ups += 1
            self.catch_up_share = max(self.catch_up_share, share)
            return None
        j = int(np.argmax(ratio))
        return f"joint A{j + 1} at {np.degrees(speed[j]):.2f} deg/s, over {np.degrees(self.limit[j]):.2f}"
