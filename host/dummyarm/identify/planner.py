"""Phase B's next stretch: the arm's joint direction that adds most on l_h1 and the shoulder.

The arm in S is the paper's 2-link chain (eq. 30): shoulder Σ_hS, humerus l_h1 at q_h1, forearm
to the grasp l_h2 at psi = q_h1 + q_h2. The planner works on the current online estimate of it
(`ArmModel`) and chooses, every stretch, a direction (dq_h1, dq_h2) among a fan of candidates:

- information: what the stop waits for, the fit's l_h1 half-width and shoulder radius, foreseen
  by the estimator's own consider analysis of the grasp's slip on the measured path so far with
  the stretch's grasp points appended (`foresight`); a stretch is scored by the robot time until
  they would meet their targets, the stretch and a lift of the humerus after it (a stretch's
  worth shows only in the rise it prepares), the measure Nahvi and Hollerbach's observability
  indices stand for, with the slip that bounds these intervals in it;
- cost: the robot's time above (its joint speed limits), and per newton of pull the grasp needs
  there (by the pull alone when no robot time or foresight is given: `can_lift`),
  the static force of eq. 2 with tau_h = 0, f = J_h^-T g_h(q_h), from a gravity model fitted
  to the grasp forces measured so far (`GravityFit`);
- feasibility: inside the arm's safe ranges (params.toml less margins) and the workspace box
  at the stretch's end, with the set point its pull needs inside the robot application's
  workspace (`lbr_application.WORKSPACE_*`); within the force budget by the model, or else the least force.

A stretch that lifts nothing is only chosen when no lifting one is feasible: it turns the forearm
to where lifting needs less force.

Why one file of over 300 lines: the arm model, its statics (the gravity fit and phase A's
resting-elbow fit), the time to the targets and the limits are what `choose` weighs against
each other for every candidate; apart, each would be read without the others it is balanced by.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

G_M_S2 = 9.81
L1_PRIOR_MM = 300.0  # the shoulder's distance before the humerus has moved: the paper's l_h0
STRETCH_DEG = 3.0  # one stretch moves the person's joints this much (|dq_h1| + |dq_h2|)
CANDIDATE_DEG = (-45.0, -20.0, 0.0, 20.0, 45.0, 70.0, 90.0, -90.0)  # direction in (q_h1, q_h2)
RANGE_MARGIN_DEG = 12.0  # the stop rule's 5 deg plus the estimate's uncertainty of q_h1, q_h2
LOW_END_SLACK_DEG = 3.0
# With the intervals foreseen (`foresight`), a lifting stretch is judged by the robot time until
# they would meet their targets: the stretch, then a lift of the humerus alone (the forearm turning
# with it), foreseen after FOLLOW_RISE_DEG of rise each and interpolated in log(width) between. A
# stretch that turns the forearm faster than the humerus adds little rise itself and yet can halve
# the slip's share of the shoulder after the rise that follows it, which a one-stretch look misses.
FOLLOW_RISE_DEG = (3.0, 8.0)
PLAN_SPACING_S = 0.1  # the planned grasp points' spacing in robot time (the foresight's 10 Hz)
# G_1 / G_2 before the elbow has lifted (GravityFit): with the paper's masses (m_1 1.55 kg,
# m_2 1.317 kg, Section IV-B) and centres of mass near mid-humerus and near the grasp it is
# about 1.6 (the twin's fits: 20.0 / 12.2 N); a lower prior starts the lift too early, with the
# forearm not yet turned far enough for the budget, and the lift then waits while it turns on
G1_PRIOR_RATIO = 1.6


def _u(a: float) -> np.ndarray:
    return np.array([math.cos(a), math.sin(a)])


def _cross(u: np.ndarray, f: np.ndarray) -> float:
    return float(u[0] * f[1] - u[1] * f[0])


@dataclass
class ArmModel:
    """The arm as the estimate has it (mm, rad, in S)."""

    shoulder_xz: np.ndarray
    l1_mm: float
    l2_mm: float

    def joints(self, grasp_xz: np.ndarray, psi_rad: float) -> tuple[float, float]:
        """(q_h1, q_h2) of the measured grasp (eq. 29)."""
        elbow = grasp_xz - self.l2_mm * _u(psi_rad)
        d = elbow - self.shoulder_xz
        q1 = math.atan2(d[1], d[0])
        return q1, math.remainder(psi_rad - q1, 2 * math.pi)

    def elbow(self, q1: float) -> np.ndarray:
        return self.shoulder_xz + self.l1_mm * _u(q1)

    def grasp(self, q1: float, q2: float) -> np.ndarray:
        """The grasp (x, z) at (q_h1, q_h2) (eq. 30)."""
        return self.elbow(q1) + self.l2_mm * _u(q1 + q2)

    def grasp_rate(self, q1: float, q2: float, dq1: float, dq2: float) -> np.ndarray:
        """d(x, z)/dt of the grasp for joint rates (dq1, dq2) (rad/s -> mm/s)."""
        n1 = np.array([-math.sin(q1), math.cos(q1)])
        n2 = np.array([-math.sin(q1 + q2), math.cos(q1 + q2)])
        return self.l1_mm * dq1 * n1 + self.l2_mm * (dq1 + dq2) * n2


@dataclass
class GravityFit:
    """The arm's gravity as the grasp must carry it: two coefficients, fitted to measured forces.

    With tau_h = 0 and a point force f at the grasp, eq. 2's statics split into two scalar
    balances: about the elbow, u_2 x f = G_2 cos(psi) (G_2 = g m_2 c_2 / l_h2), and about the
    shoulder less the elbow, u_1 x f = G_1 cos(q_h1) (G_1 = g (m_1 c_1 / l_h1 + m_2)).
    G_2 is fitted while the forearm turns about its resting elbow; G_1 only once the elbow is
    off the table (before, the table carries part of the humerus), and until then it is taken
    as the largest of what the samples show and G1_PRIOR_RATIO G_2.
    """

    g2_num: float = 0.0
    g2_den: float = 0.0
    g1_num: float = 0.0
    g1_den: float = 0.0
    g1_seen: float = 0.0
    # measured over modelled force while the elbow is up: the point-force statics leave out what
    # the grasp's rotational spring carries, so the model runs high (a lift that needs 20 N is
    # predicted at 25); the ratio, once seen, scales the prediction (1 until then: conservative)
    scale: float = 1.0

    SCALE_RANGE = (0.6, 1.2)
    SCALE_RATE = 0.02  # per sample (100 Hz): about 0.5 s

    def calibrate(self, q1: float, q2: float, lift_force: np.ndarray) -> None:
        """Follow the measured force against the model's at (q_h1, q_h2), the elbow off the table."""
        model = float(np.linalg.norm(self._force(q1, q2)))
        if not math.isfinite(model) or model < 5.0:
            return
        ratio = min(max(float(np.linalg.norm(lift_force)) / model, self.SCALE_RANGE[0]), self.SCALE_RANGE[1])
        self.scale += self.SCALE_RATE * (ratio - self.scale)

    def add(self, q1: float, psi: float, lift_force: np.ndarray, elbow_up: bool) -> None:
        c2, c1 = math.cos(psi), math.cos(q1)
        self.g2_num += _cross(_u(psi), lift_force) * c2
        self.g2_den += c2 * c2
        a = _cross(_u(q1), lift_force)
        if elbow_up:
            self.g1_num += a * c1
            self.g1_den += c1 * c1
        elif c1 > 0.5:
            self.g1_seen = max(self.g1_seen, a / c1)

    @property
    def g2_n(self) -> float:
        return self.g2_num / self.g2_den if self.g2_den > 1.0 else 15.0

    @property
    def g1_n(self) -> float:
        if self.g1_den > 1.0:
            return self.g1_num / self.g1_den
        return max(self.g1_seen, G1_PRIOR_RATIO * self.g2_n)

    def force(self, q1: float, q2: float) -> np.ndarray:
        """The static lift force (x, z) the grasp needs at (q_h1, q_h2), N (f = J_h^-T g_h), scaled
        by what the measured forces showed."""
        return self.scale * self._force(q1, q2)

    def _force(self, q1: float, q2: float) -> np.ndarray:
        u1, u2 = _u(q1), _u(q1 + q2)
        rows = np.array([[-u1[1], u1[0]], [-u2[1], u2[0]]])
        rhs = np.array([self.g1_n * math.cos(q1), self.g2_n * math.cos(q1 + q2)])
        if abs(np.linalg.det(rows)) < 0.05:  # humerus and forearm nearly in line: no static lift
            return np.array([math.inf, math.inf])
        return np.linalg.solve(rows, rhs)


@dataclass
class RestingElbowFit:
    """Phase A's own fit: the grasp on its circle about a resting elbow, eq. 30 with q_h1 fixed.

    With the elbow E still, every sample gives x_G = E + l_h2 (cos psi, sin psi), linear in
    (E_x, E_z, l_h2); psi is the grasp's measured orientation. The samples of a smooth path are
    not independent: the half-width counts one per `CORRELATED_SAMPLES`, and adds the grasp-slip
    budget, which moves the grasp along the forearm and so l_h2 by as much.
    """

    slip_mm: float
    ata: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    atb: np.ndarray = field(default_factory=lambda: np.zeros(3))
    btb: float = 0.0
    n: int = 0
    psi_lo: float = math.inf
    psi_hi: float = -math.inf

    CORRELATED_SAMPLES = 10
    MIN_TURN_DEG = 10.0

    def add(self, grasp_xz: np.ndarray, psi: float) -> None:
        c, s = math.cos(psi), math.sin(psi)
        rows = np.array([[1.0, 0.0, c], [0.0, 1.0, s]])
        self.ata += rows.T @ rows
        self.atb += rows.T @ grasp_xz
        self.btb += float(grasp_xz @ grasp_xz)
        self.n += 1
        self.psi_lo, self.psi_hi = min(self.psi_lo, psi), max(self.psi_hi, psi)

    def solve(self) -> tuple[np.ndarray, float, float] | None:
        """(elbow (x, z), l_h2, l_h2's 95 % half-width), mm; None before the forearm has turned."""
        if math.degrees(self.psi_hi - self.psi_lo) < self.MIN_TURN_DEG or self.n < 20:
            return None
        theta = np.linalg.solve(self.ata, self.atb)
        rss = max(self.btb - float(theta @ self.atb), 0.0)
        sigma2 = rss / max(2 * self.n - 3, 1)
        var = sigma2 * float(np.linalg.inv(self.ata)[2, 2]) * self.CORRELATED_SAMPLES
        return theta[:2], float(theta[2]), 1.96 * math.sqrt(var) + self.slip_mm


@dataclass(frozen=True)
class Limits:
    """Where a stretch may end: the arm's safe ranges, the workspace box in S and the force budget."""

    q1_range_deg: tuple[float, float]
    q2_range_deg: tuple[float, float]
    box_x_mm: tuple[float, float]
    box_z_mm: tuple[float, float]
    force_budget_n: float
    # the robot application's workspace for the set point (lbr_application.WORKSPACE_*, less a
    # margin) and the spring's stiffness: the set point leads the grasp by the force / K
    setpoint_x_mm: tuple[float, float] = (-math.inf, math.inf)
    setpoint_z_mm: tuple[float, float] = (-math.inf, math.inf)
    stiffness_n_mm: float = 0.1

    def admits_setpoint(self, grasp_xz: np.ndarray, force_xz: np.ndarray) -> bool:
        """Whether the set point pulling `force_xz` at the grasp `grasp_xz` is inside the app's box."""
        x, z = np.asarray(grasp_xz, float) + np.asarray(force_xz, float) / self.stiffness_n_mm
        return bool(
            self.setpoint_x_mm[0] <= x <= self.setpoint_x_mm[1]
            and self.setpoint_z_mm[0] <= z <= self.setpoint_z_mm[1]
        )

    def admits(self, model: ArmModel, q1: float, q2: float) -> str | None:
        """Why (q_h1, q_h2) is out, or None."""
        # The arm rests on its stops, so the low ends bound only by the stop rule's margin (5 deg)
        # less what the estimate of q_h1 may be off there.
        m, low = RANGE_MARGIN_DEG, LOW_END_SLACK_DEG
        if not self.q1_range_deg[0] - low <= math.degrees(q1) <= self.q1_range_deg[1] - m:
            return "shoulder range"
        if not self.q2_range_deg[0] - low <= math.degrees(q2) <= self.q2_range_deg[1] - m:
            return "elbow range"
        x, z = model.grasp(q1, q2)
        if not (self.box_x_mm[0] <= x <= self.box_x_mm[1] and self.box_z_mm[0] <= z <= self.box_z_mm[1]):
            return "workspace"
        return None


@dataclass
class Choice:
    dq_unit: tuple[float, float]  # (dq_h1, dq_h2) per unit of joint motion (|dq1| + |dq2| = 1)
    score: float
    force_n: float
    why: str  # "information" or "force": lifting, or only turning the forearm to lift for less


def _unit(a_deg: float) -> tuple[float, float]:
    """(dq_h1, dq_h2) of direction `a_deg` in the joint plane, |dq1| + |dq2| = 1."""
    a = math.radians(a_deg)
    d1, d2 = math.cos(a), math.sin(a)
    norm = abs(d1) + abs(d2)
    return d1 / norm, d2 / norm


def _piece(
    model: ArmModel,
    q1: float,
    q2: float,
    d: tuple[float, float],
    length: float,
    seconds: Callable[[np.ndarray, float], float],
) -> tuple[np.ndarray, np.ndarray, float]:
    """The grasp points (x, z; psi) of `length` rad of joint motion along d from (q1, q2), one per
    PLAN_SPACING_S of the robot's time, and that time."""
    t = seconds(
        model.grasp(q1 + length * d[0], q2 + length * d[1]) - model.grasp(q1, q2), length * (d[0] + d[1])
    )
    k = np.linspace(0.0, 1.0, max(int(t / PLAN_SPACING_S), 1) + 1)[1:]
    a1, a2 = q1 + length * d[0] * k, q2 + length * d[1] * k
    xz = np.array([model.grasp(u, v) for u, v in zip(a1, a2, strict=True)])
    return xz, a1 + a2, t


def time_to_target(
    model: ArmModel,
    q1: float,
    q2: float,
    d: tuple[float, float],
    limits: Limits,
    seconds: Callable[[np.ndarray, float], float],
    foresee: Callable[[np.ndarray, np.ndarray], float],
) -> tuple[float, float]:
    """(robot seconds until the foreseen intervals meet their targets, inf where they do not
    shrink; the foreseen ratio at the last look) for a stretch along d and the lift after it."""
    stretch = math.radians(STRETCH_DEG)
    xz, psi, t = _piece(model, q1, q2, d, stretch, seconds)
    ratio = foresee(xz, psi)
    if ratio <= 1.0:
        return t * ratio, ratio  # met within the stretch: about where (the width shrinks with it)
    p1, p2, done_rad = q1 + stretch * d[0], q2 + stretch * d[1], 0.0
    looks = [(t, ratio)]
    for rise_deg in FOLLOW_RISE_DEG:
        length = math.radians(rise_deg) - done_rad
        if limits.admits(model, p1 + length, p2) is not None:
            break
        xz_b, psi_b, t_b = _piece(model, p1, p2, (1.0, 0.0), length, seconds)
        xz, psi, t = np.vstack([xz, xz_b]), np.concatenate([psi, psi_b]), t + t_b
        p1, done_rad = p1 + length, done_rad + length
        looks.append((t, foresee(xz, psi)))
        if looks[-1][1] <= 1.0:
            break
    (t0, r0), (t1, r1) = looks[-2] if len(looks) > 1 else looks[-1], looks[-1]
    if r1 <= 1.0:  # between the last two looks, log(ratio) taken as linear in time
        return t0 + (t1 - t0) * math.log(r0) / max(math.log(r0 / r1), 1e-9), r1
    if len(looks) > 1 and r1 < r0 and math.isfinite(r0):  # beyond the last look, at the same rate
        return t1 + (t1 - t0) * math.log(r1) / math.log(r0 / r1), r1
    return math.inf, r1


def choose(
    model: ArmModel,
    gravity: GravityFit,
    q1: float,
    q2: float,
    limits: Limits,
    seconds: Callable[[np.ndarray, float], float] | None = None,
    reachable: Callable[[np.ndarray, float], bool] | None = None,
    foresee: Callable[[np.ndarray, np.ndarray], float] | None = None,
) -> Choice | None:
    """The next stretch's direction from (q_h1, q_h2), or None when none is admissible.

    `seconds(d_xz_mm, d_psi_rad)`: how long the robot needs, within its joint speed limits, to
    move the grasp by that much; `foresee(grasp_xz_mm, psi_rad)`: the fit's widths over their
    targets on the path so far plus those planned grasp points (`Foresight.ratio` at the current
    estimate). With both, a lifting stretch scores 1 / (the robot seconds until the targets would
    be met, `time_to_target`) per newton; without them, by its pull alone.
    `reachable(setpoint_xz_mm, psi_rad)`: whether the robot can take that set point with room (it
    leads the grasp by the pull / K, so the robot's reach runs out before the grasp's); a lift it
    cannot reach is left out, and a forearm turn (which brings the grasp back towards the
    shoulder, and the robot) is then taken whatever its pull.

    Ranges and workspace exclude a candidate; the force model (fitted, so only as good as the
    forces seen so far) ranks them: a lifting stretch within the budget first, by its score;
    else a forearm turn that lowers the force lifting needs; else the lifting stretch that needs
    least (the set point's spring stays bounded by the budget whatever the model says, and an
    arm that does not follow is a stop on force).
    """
    f_now = float(np.linalg.norm(gravity.force(q1, q2)))
    within: Choice | None = None
    least: Choice | None = None
    turn: Choice | None = None
    turns: list[Choice] = []
    out_of_reach = False
    stretch = math.radians(STRETCH_DEG)
    for a_deg in CANDIDATE_DEG:
        d1, d2 = _unit(a_deg)
        e1, e2 = q1 + stretch * d1, q2 + stretch * d2
        if limits.admits(model, e1, e2) is not None:
            continue
        force_end = gravity.force(e1, e2)
        f_end = float(np.linalg.norm(force_end))
        if d1 > 1e-6:
            if math.isfinite(f_end) and not limits.admits_setpoint(model.grasp(e1, e2), force_end):
                continue  # the pull that lifts would take the set point out of the application's box
            setpoint = model.grasp(e1, e2) + force_end / limits.stiffness_n_mm
            if reachable is not None and math.isfinite(f_end) and not reachable(setpoint, e1 + e2):
                out_of_reach = True
                continue
            if foresee is not None and seconds is not None:
                t_target, ratio = time_to_target(model, q1, q2, (d1, d2), limits, seconds, foresee)
                # past the horizon: ranked below every stretch that meets the targets, by how far off
                score = 1.0 / t_target if math.isfinite(t_target) else 1e-6 / max(ratio, 1.0)
            else:
                score = 1.0
            choice = Choice((d1, d2), score / max(f_end, 1.0), f_end, "information")
            if f_end <= limits.force_budget_n and (within is None or choice.score > within.score):
                within = choice
            if least is None or f_end < least.force_n:
                least = choice
        elif d2 > 0.0 and (turn is None or f_end < turn.force_n):
            turns.append(Choice((d1, d2), 0.0, f_end, "force"))
    lower = [c for c in turns if c.force_n < f_now]
    turn = min(lower or (turns if out_of_reach else []), key=lambda c: c.force_n, default=None)
    return within or turn or least


def can_lift(
    model: ArmModel,
    gravity: GravityFit,
    q1: float,
    q2: float,
    limits: Limits,
    reachable: Callable[[np.ndarray, float], bool] | None = None,
) -> bool:
    """Whether a stretch that lifts the humerus from (q_h1, q_h2) is admissible within the force budget."""
    choice = choose(model, gravity, q1, q2, limits, reachable=reachable)
    return choice is not None and choice.why == "information" and choice.force_n <= limits.force_budget_n
