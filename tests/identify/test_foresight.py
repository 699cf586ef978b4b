"""The planner's foresight: the fit's slip-dominated intervals for a planned stretch, and how a
stretch is judged by the robot time until they meet their targets."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from dummyarm.identify import planner
from dummyarm.identify.foresight import DECIMATE, Foresight

SHOULDER = np.array([-442.7, 80.6])
L1, L2 = 270.0, 180.0
THETA = np.array([L1, L2, *SHOULDER])
MODEL = planner.ArmModel(SHOULDER, L1, L2)


def _pieces(q1: float, q2: float, pieces: list[tuple[float, float, float]]):
    """(q_h1, q_h2) every 0.1 deg of joint motion along each piece (dq_h1, dq_h2, deg of rise)."""
    for d1, d2, rise_deg in pieces:
        for _ in range(int(rise_deg / d1 * 10)):
            q1, q2 = q1 + math.radians(0.1) * d1, q2 + math.radians(0.1) * d2
            yield q1, q2


def _history(
    turn_deg: float = 23.0, rise: list[tuple[float, float, float]] | None = None
) -> tuple[Foresight, float, float]:
    """The arm extended on the table (q_h1 -10 deg), the forearm turned by `turn_deg` about its
    resting elbow at 100 Hz as phase A leaves it, then the measured `rise` pieces; with the
    (q_h1, q_h2) where it ends."""
    rng = np.random.default_rng(3)
    fs = Foresight(2.5, 5.0, 5.0)
    q1, q2 = math.radians(-10.0), math.radians(turn_deg)
    for a in np.radians(np.linspace(0.0, turn_deg, int(turn_deg * 65))):
        fs.add(MODEL.grasp(q1, a) + rng.normal(0.0, 0.02, 2), q1 + a)
    for a1, a2 in _pieces(q1, q2, rise or []):
        fs.add(MODEL.grasp(a1, a2) + rng.normal(0.0, 0.02, 2), a1 + a2)
        q1, q2 = a1, a2
    return fs, q1, q2


def _plan(q1: float, q2: float, pieces: list[tuple[float, float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """Planned grasp points (x, z; psi) from (q_h1, q_h2)."""
    qs = list(_pieces(q1, q2, pieces))
    return np.array([MODEL.grasp(a, b) for a, b in qs]), np.array([a + b for a, b in qs])


def test_the_foresight_keeps_one_sample_in_ten():
    fs, _, _ = _history()
    assert len(fs._xz) == math.ceil(int(23.0 * 65) / DECIMATE)


def test_without_an_arc_the_shoulder_cannot_be_foreseen():
    fs, _, _ = _history()
    l1, shoulder = fs.widths(THETA, np.zeros((0, 2)), np.zeros(0))
    assert shoulder > 50.0 or not math.isfinite(shoulder)
    assert l1 > 5.0 or not math.isfinite(l1)


def test_the_shoulder_narrows_as_the_planned_rise_grows():
    fs, q1, q2 = _history()
    widths = [fs.widths(THETA, *_plan(q1, q2, [(1.0, 0.0, rise)]))[1] for rise in (4.0, 10.0, 20.0, 30.0)]
    assert all(a > b for a, b in itertools.pairwise(widths))
    assert widths[-1] < 0.5 * widths[0]


def test_a_forearm_turning_ahead_of_the_humerus_leaves_the_slip_less_of_the_shoulder():
    """What the foresight is for (docs/identify.md, "Planning against the slip"): after a rise
    begun with the forearm turning as fast as the humerus (as the spring begins a lift), the same
    8 deg more of rise leave the shoulder's interval narrower when its first 2 turn the forearm
    ahead of the humerus than when the humerus rises alone: a difference a look one stretch
    ahead (the first 2 deg alone) does not show."""
    fs, q1, q2 = _history(14.0, [(0.5, 0.5, 2.0)])
    straight = fs.widths(THETA, *_plan(q1, q2, [(1.0, 0.0, 8.0)]))[1]
    turned_first = fs.widths(THETA, *_plan(q1, q2, [(0.27, 0.73, 2.0), (1.0, 0.0, 6.0)]))[1]
    assert turned_first < 0.6 * straight
    assert (
        fs.widths(THETA, *_plan(q1, q2, [(0.27, 0.73, 2.0)]))[1]
        > fs.widths(THETA, *_plan(q1, q2, [(1.0, 0.0, 2.0)]))[1]
    )


def _seconds(d_xz_mm: np.ndarray, d_psi_rad: float) -> float:
    """A robot that moves the grasp at 5 mm/s and turns it at 1.5 deg/s, whichever takes longer."""
    return max(float(np.linalg.norm(d_xz_mm)) / 5.0, abs(d_psi_rad) / math.radians(1.5))


def _limits() -> planner.Limits:
    return planner.Limits((-10.0, 180.0), (0.0, 145.0), (-540.0, 300.0), (-30.0, 540.0), 26.0)


def test_time_to_target_is_finite_once_the_widths_would_shrink_below_it():
    fs, q1, q2 = _history()

    def foresee(xz: np.ndarray, psi: np.ndarray) -> float:
        return fs.ratio(THETA, xz, psi)

    t, _ = planner.time_to_target(MODEL, q1, q2, (1.0, 0.0), _limits(), _seconds, foresee)
    assert math.isfinite(t) and t > 0.0
    # a foresight that never shrinks has no time to its target
    t_never, r_never = planner.time_to_target(
        MODEL, q1, q2, (1.0, 0.0), _limits(), _seconds, lambda xz, psi: 3.0
    )
    assert t_never == math.inf and r_never == 3.0


def test_with_the_foresight_the_planner_still_lifts_within_the_budget_and_the_ranges():
    fs, q1, q2 = _history(40.0)
    gravity = planner.GravityFit(g2_num=12.0, g2_den=2.0, g1_num=40.0, g1_den=2.0)
    choice = planner.choose(
        MODEL,
        gravity,
        q1,
        q2,
        _limits(),
        _seconds,
        None,
        lambda xz, psi: fs.ratio(THETA, xz, psi),
    )
    assert choice is not None and choice.why == "information" and choice.dq_unit[0] > 0.0
    assert choice.force_n <= 26.0
    # a foresight that sees nothing shrink still leaves a lifting choice, ranked by force
    blind = planner.choose(MODEL, gravity, q1, q2, _limits(), _seconds, None, lambda xz, psi: 3.0)
    assert blind is not None and blind.why == "information"
    assert blind.score == pytest.approx(1e-6 / 3.0 / max(blind.force_n, 1.0))
